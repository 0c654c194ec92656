#!/usr/bin/env python3
"""The team server's mirror votes against the simulator's truth.

Reads the stderr of a `sim_team challenge --mode team` run made with
RUST_LOG=sim_team::world=trace,sim_team::challenge=debug,team_server::merge=trace
and prints, per condition (and likeness), how many of the server's votes
flagged a robot (more teammates see it turned than as they do, and at least
two) while it was right and while it was mirrored, and the pooled hall
contrast ratio (`hall contrast` trace: contrast / agreement) the votes that
asked for it saw. The server votes on every robot after each contribution,
so a robot flagged for a second counts many times.

Usage: sixteenth-votes-by-truth.py LOG [LOG ...]
"""
import collections
import re
import sys

FIELD = re.compile(r"(\w+)=(\S+)")


def main(paths):
    mirrored = {}
    key = None
    ratio = {}
    votes = collections.Counter()
    ratios = collections.defaultdict(list)
    for path in paths:
        with open(path) as f:
            for line in f:
                if "a trial starts" in line:
                    v = dict(FIELD.findall(line))
                    key = (v["condition"], v["likeness"])
                    mirrored = {}
                    continue
                if "world: truth" in line:
                    v = dict(FIELD.findall(line))
                    if v["team"] == "0":
                        mirrored[v["player"]] = v["mirrored"] == "true"
                elif "hall contrast" in line:
                    v = dict(FIELD.findall(line))
                    ratio[v["player"]] = float(v["contrast"]) / max(float(v["agreement"]), 1e-9)
                elif "mirror vote" in line:
                    v = dict(FIELD.findall(line))
                    p = v["player"]
                    same, turned = int(v["same"]), int(v["turned"])
                    truth = "mirrored" if mirrored.get(p, False) else "right"
                    votes[(key, truth, turned > same and turned >= 2)] += 1
                    if p in ratio:
                        ratios[(key, truth)].append(ratio.pop(p))
    print("condition likeness truth: votes flagging / votes; hall contrast ratio p5 p50 p95")
    for k in sorted({(k, t) for (k, t, _) in votes}):
        flagged, all_votes = votes[(k[0], k[1], True)], votes[(k[0], k[1], True)] + votes[(k[0], k[1], False)]
        r = sorted(ratios.get(k, []))
        q = (lambda x: f"{r[min(len(r) - 1, int(len(r) * x))]:.1f}") if r else (lambda x: "-")
        print(f"{k[0][0]} {k[0][1]} {k[1]}: {flagged} / {all_votes}; {q(0.05)} {q(0.5)} {q(0.95)} ({len(r)})")


if __name__ == "__main__":
    main(sys.argv[1:])
