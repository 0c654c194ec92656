#!/usr/bin/env python3
"""Which histogram bins a robot's frames moved mass between, against its own
tiles, in the second before a flip.

Build with docs/experiments/twenty-seventh-percept-diagnosis.patch applied, then:

  RA_DIAG=1 RA_DIAG_H=1 target/release/sim_team challenge --condition heads-on-ball \
    --mode team --trials 550 --shard K/550 --jobs 1 --json 2>&1 >/dev/null \
    | grep "DIAG p=P " > diag.txt
  python3 docs/experiments/twenty-seventh-shifted-mass.py diag.txt P FLIP_TIME_S

P is the player that flipped, FLIP_TIME_S the time of the wrong flip (both from
RUST_LOG=sim_team::challenge=debug,robot_agent::agent=debug).
"""
import collections
import re
import sys

path, player, flip = sys.argv[1], sys.argv[2], float(sys.argv[3])
pairs = collections.Counter()
n = 0
for line in open(path):
    if not line.startswith(f"DIAG p={player} "):
        continue
    t = float(re.search(r"t=([\d.]+)", line).group(1))
    if not flip - 1.0 <= t < flip:
        continue
    for m in re.finditer(r"<(\d+) px\d+ va[\d.]+ n(\d+) h=\[([^\]]*)\] mu=\[([^\]]*)\]", line):
        h = [float(x) for x in m.group(3).split(",")]
        mu = [float(x) for x in m.group(4).split(",")]
        d = [a - b for a, b in zip(h, mu)]
        gain = max(range(len(d)), key=lambda b: d[b])
        loss = min(range(len(d)), key=lambda b: d[b])
        if d[gain] > 0.2:
            pairs[(loss, gain)] += 1
        n += 1
print(path, "percepts", n, "mass moved (from bin, to bin):", pairs.most_common(6))
