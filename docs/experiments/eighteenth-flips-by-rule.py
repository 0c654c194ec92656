#!/usr/bin/env python3
"""Every flip of a `sim_team challenge` run, by the rule that sent it and
whether it was wrong (it made a right pose worse), with the evidence of the
in-doubt contradiction flips (frames, their geometric-mean contradiction).

    RUST_LOG=sim_team::world=debug,robot_agent::agent=debug \
      sim_team challenge --condition near-symmetric --likeness 1,0.75 \
      --mode solo --trials 50 --jobs 2 --json > rows.json 2> run.log
    python3 docs/experiments/eighteenth-flips-by-rule.py run.log

A wrong flip (`sim_team::world::sensing`, "a wrong flip") is matched to the
agent's flip command of the same player within 0.35 s of it; the other flips
count as right (they did not make a pose worse, `flip_makes_it_worse`)."""
import collections
import re
import sys


def fields(line):
    return dict(re.findall(r"(\w+)=(\S+)", line))


def value(d, k):
    v = d.get(k, "nan").replace("Some(", "").replace(")", "")
    try:
        return float(v)
    except ValueError:
        return v


def flips(path):
    out, recent = [], []
    for line in open(path):
        if "robot_agent::agent: command" in line and "FlipPose" in line:
            d = fields(line)
            d["wrong"] = False
            recent = (recent + [d])[-40:]
            out.append(d)
        elif "sim_team::world::sensing: a wrong flip" in line:
            d = fields(line)
            for c in reversed(recent):
                if c["player"] == d["player"] and abs(float(c["time_s"]) - float(d["t"])) < 0.35:
                    c["wrong"] = True
                    break
            else:
                print("a wrong flip without its command:", line.strip()[:120])
    return out


def quantiles(v):
    v = sorted(v)
    return " ".join("%.3g" % v[int(q * (len(v) - 1))] for q in (0, 0.1, 0.25, 0.5, 0.75, 0.9, 1)) if v else "-"


def main(paths):
    for path in paths:
        fl = flips(path)
        print(path, len(fl), "flips,", sum(f["wrong"] for f in fl), "wrong")
        by = collections.Counter((value(f, "flip_reason"), value(f, "flip_pose_confirmed"), f["wrong"]) for f in fl)
        for (reason, confirmed, wrong), n in sorted(by.items()):
            print(f"  {reason:12} confirmed={confirmed:5} {'wrong' if wrong else 'right'}: {n}")
        for wrong in (False, True):
            sel = [f for f in fl if value(f, "flip_reason") == "Contradicted"
                   and value(f, "flip_pose_confirmed") == "false" and f["wrong"] == wrong]
            print(f"  in doubt, contradiction rule, {'wrong' if wrong else 'right'} ({len(sel)}); quantiles 0 .1 .25 .5 .75 .9 1")
            print("    frames       ", quantiles([value(f, "flip_frames") for f in sel]))
            print("    contradiction", quantiles([value(f, "flip_contradiction") for f in sel]))


if __name__ == "__main__":
    main(sys.argv[1:])
