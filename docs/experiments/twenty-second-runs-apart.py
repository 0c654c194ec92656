#!/usr/bin/env python3
"""How far apart two runs of the same trial are: each robot's believed
position (the agents' frame traces) in one run against the other, at a few
times, metres (team 1's players 1 to 5 in turn).

    for g in off on; do
      RUST_LOG=robot_agent::agent=trace sim_team challenge --condition heads-on-ball \
        --mode team --gaze $g --trials 50 --shard 19/50 --jobs 1 --json > /dev/null 2> $g.log
    done
    python3 docs/experiments/twenty-second-runs-apart.py off.log on.log

The believed position stands for the true one while the pose is right
(within 1 m), as it is until the trial's event."""
import math
import re
import sys

TIMES = (1, 5, 10, 15, 20, 25, 30, 35, 40, 45, 47.9)


def positions(path):
    out = {}
    pattern = re.compile(r"frame team=1 player=(\d) time_s=([\d.]+) .* x=([-\d.e]+) y=([-\d.e]+)")
    for line in open(path):
        m = pattern.search(line)
        if m:
            out[(int(m[1]), round(float(m[2]), 1))] = (float(m[3]), float(m[4]))
    return out


def main(a_path, b_path):
    a, b = positions(a_path), positions(b_path)
    print("time s  " + "  ".join(f"player {p}" for p in range(1, 6)))
    for t in TIMES:
        cells = []
        for p in range(1, 6):
            k = (p, round(t, 1))
            cells.append(f"{math.dist(a[k], b[k]):8.2f}" if k in a and k in b else "       -")
        print(f"{t:6.1f}  " + "  ".join(cells))


if __name__ == "__main__":
    main(*sys.argv[1:3])
