#!/usr/bin/env python3
"""How strongly a right robot's own frames favour the mirror before anything
happened to it: the question behind calibrating the flip gates on a robot's
own trusted time (from the start, where the rules put it, to its first
command), as a radar's constant-false-alarm-rate gate calibrates on noise.

For every robot of team 0 but the one under test, until its first command
(a fall's reset orientation, a flip, a purge), the frames that score both
poses (margin above 0) with a mirror contrast of at least MIN_CONTRAST, and
over every window of WINDOW_S seconds of them with at least 3 frames, the
geometric mean of their contradiction (1 / margin): the largest window of
the warm-up (before 20 s) and of play, as quantiles over the robots.

    RUST_LOG=sim_team::world=debug,sim_team::challenge=debug,robot_agent::agent=trace \\
      sim_team challenge --condition near-symmetric --likeness 1 --mode solo \\
      --trials 50 --shard 1/2 --jobs 1 --json > part1.json 2> part1.log
    (the same with --shard 2/2; --jobs 1 keeps each trial's lines together)
    python3 docs/experiments/twenty-third-trusted-windows.py 5 0.5 part1.log part2.log
"""
import collections
import math
import re
import sys

FRAME = re.compile(
    r"agent: frame team=\d+ player=(\d+) time_s=([0-9.]+) .*?"
    r"frame_margin=(None|Some\(([0-9.e-]+)\)) mirror_contrast=(None|Some\(([0-9.e-]+)\))"
)
COMMAND = re.compile(r"agent: command team=\d+ player=(\d+) time_s=([0-9.]+)")
START = re.compile(r"a trial starts .* index=(\d+) subject=(\d+)")
WARM_UP_S = 20.0


def quantiles(v):
    v = sorted(v)
    n = len(v)
    return [round(v[min(n - 1, int(f * n))], 2) for f in (0, 0.1, 0.25, 0.5, 0.75, 0.9, 0.95, 1)]


def main():
    min_contrast, window_s, logs = float(sys.argv[1]), float(sys.argv[2]), sys.argv[3:]
    robots = []
    for path in logs:
        trial, subject, ended = None, None, set()
        frames = collections.defaultdict(list)
        for line in open(path):
            m = START.search(line)
            if m:
                trial, subject, ended = int(m.group(1)), int(m.group(2)) + 1, set()
                continue
            m = FRAME.search(line)
            if m:
                player, t = int(m.group(1)), float(m.group(2))
                key = (path, trial, player)
                if player == subject or key in ended or not (m.group(4) and m.group(6)):
                    continue
                margin, contrast = float(m.group(4)), float(m.group(6))
                if margin > 0 and contrast >= min_contrast:
                    frames[key].append((t, 1 / margin))
                continue
            m = COMMAND.search(line)
            if m:
                ended.add((path, trial, int(m.group(1))))
        for fs in frames.values():
            warm = play = 0.0
            for i, (t0, _) in enumerate(fs):
                w = [c for (t, c) in fs[i:] if t < t0 + window_s]
                if len(w) >= 3:
                    g = math.exp(sum(math.log(c) for c in w) / len(w))
                    if t0 < WARM_UP_S:
                        warm = max(warm, g)
                    else:
                        play = max(play, g)
            robots.append((warm, play, sum(1 for f in fs if f[0] < WARM_UP_S), sum(1 for f in fs if f[0] >= WARM_UP_S)))
    print(len(robots), "robots; quantiles 0 .1 .25 .5 .75 .9 .95 1")
    print("  largest window, warm-up", quantiles([r[0] for r in robots]))
    print("  largest window, play   ", quantiles([r[1] for r in robots]))
    print("  frames counted, warm-up", quantiles([r[2] for r in robots]))
    print("  frames counted, play   ", quantiles([r[3] for r in robots]))


if __name__ == "__main__":
    main()
