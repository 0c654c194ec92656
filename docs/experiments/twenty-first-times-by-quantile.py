#!/usr/bin/env python3
"""Times to a correct pose of `sim_team challenge` rows beyond the median:
the 75th and 90th percentiles (nearest rank, a trial not corrected within
60 s counting as never), the mean of the trials corrected, and how many
took longer than 5 s, one line a row.

    sim_team challenge --condition heads-on-ball --mode solo,team --gaze both \
      --trials 50 --jobs 2 --json > rows.json
    python3 docs/experiments/twenty-first-times-by-quantile.py rows.json

Any number of files (their rows are listed in turn)."""
import json
import math
import sys


def nearest_rank(times, share):
    """The time at `share` of the sorted `times` (inf: never)."""
    return times[max(1, math.ceil(share * len(times))) - 1]


def show(t):
    return "never" if t == math.inf else f"{t:.1f}"


def main(paths):
    for path in paths:
        with open(path) as f:
            rows = json.load(f)
        for r in rows:
            times = sorted(
                math.inf if o["time_s"] is None else o["time_s"] for o in r["outcomes"]
            )
            done = [t for t in times if t != math.inf]
            mean = sum(done) / len(done) if done else math.inf
            name = r["condition"] if r.get("likeness") is None else f"{r['condition']} {r['likeness']:.2f}"
            gaze = "on" if r.get("active_gaze") else "off"
            print(
                f"{name:22} {r['mode']:5} gaze {gaze:3} trials {len(times):3} "
                f"p50 {show(nearest_rank(times, 0.5)):>5} p75 {show(nearest_rank(times, 0.75)):>5} "
                f"p90 {show(nearest_rank(times, 0.9)):>5} mean {show(mean):>5} "
                f"over 5 s {sum(t > 5.0 for t in times):3}"
            )


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
