#!/usr/bin/env python3
"""Every flip of a `sim_team challenge` run by the rule that sent it and
whether it was wrong, and every flip of a robot's own room that came after
a flip on the team's word (time since it, right or wrong).

    RUST_LOG=robot_agent::agent=debug,sim_team::world=debug,sim_team::challenge=debug \
      sim_team challenge --condition heads-on-ball,learned-in-play,another-day,another-camera,crowded \
      --mode team --trials 50 --shard k/2 --jobs 1 --json > rows-k.json 2> run-k.log
    python3 docs/experiments/twenty-second-flips-after-the-teams-word.py run-1.log run-2.log

A run of one worker thread (`--jobs 1`) logs its trials one after the
other; a wrong flip ("a wrong flip: the pose was right") is matched to the
agent's flip command of the same player within 0.35 s of it."""
import collections
import re
import sys


def fields(line):
    return dict(re.findall(r"(\w+)=(\S+)", line))


def trials(path):
    out, cur = [], None
    for line in open(path):
        if "a trial starts" in line:
            d = fields(line)
            cur = {"name": d["condition"] + d.get("likeness", ""), "index": d["index"], "flips": []}
            out.append(cur)
        elif cur is None:
            continue
        elif "robot_agent::agent: command" in line and "FlipPose" in line:
            d = fields(line)
            d["wrong"] = False
            cur["flips"].append(d)
        elif "a wrong flip: the pose was right" in line:
            d = fields(line)
            for c in reversed(cur["flips"]):
                if c["player"] == d["player"] and abs(float(c["time_s"]) - float(d["t"])) < 0.35:
                    c["wrong"] = True
                    break
    return out


def main(paths):
    by_rule = collections.Counter()
    after = []
    for path in paths:
        for trial in trials(path):
            last = {}
            for f in trial["flips"]:
                rule = f["flip_reason"].replace("Some(", "").replace(")", "")
                by_rule[(rule, f["wrong"])] += 1
                prev = last.get(f["player"])
                if prev and prev[1] == "Team" and rule != "Team":
                    after.append((trial["name"], trial["index"], f["player"], float(f["time_s"]) - prev[0], rule, f["wrong"]))
                last[f["player"]] = (float(f["time_s"]), rule)
    for (rule, wrong), n in sorted(by_rule.items()):
        print(f"{rule:14} {'wrong' if wrong else 'right'}: {n}")
    print("room flips after a flip on the team's word:")
    for name, index, player, gap, rule, wrong in after:
        print(f"  {name} trial {index} player {player}: {rule} {gap:.1f} s after, {'wrong' if wrong else 'right'}")


if __name__ == "__main__":
    main(sys.argv[1:])
