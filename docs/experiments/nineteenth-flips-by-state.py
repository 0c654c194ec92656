#!/usr/bin/env python3
"""Every flip of a `sim_team challenge` run, by the rule that sent it and
whether the room had confirmed the pose, right against wrong, with the
evidence each carried (frames, their geometric-mean contradiction, how long
the pose had been confirmed).

    RUST_LOG=sim_team::world=debug,robot_agent::agent=debug \
      sim_team challenge --condition near-symmetric --likeness 0,0.5,0.75,0.9,1 \
      --mode solo --trials 50 --jobs 2 --json > rows.json 2> run.log
    python3 docs/experiments/nineteenth-flips-by-state.py run.log

Flips are matched to wrong flips as in `eighteenth-flips-by-rule.py` (the
agent's flip command of the same player within 0.35 s of the world's "a
wrong flip")."""
import collections
import importlib.util
import os
import sys

here = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("by_rule", os.path.join(here, "eighteenth-flips-by-rule.py"))
by_rule = importlib.util.module_from_spec(spec)
spec.loader.exec_module(by_rule)

for path in sys.argv[1:]:
    fl = by_rule.flips(path)
    print(path, len(fl), "flips,", sum(f["wrong"] for f in fl), "wrong")
    groups = collections.defaultdict(list)
    for f in fl:
        groups[(by_rule.value(f, "flip_reason"), by_rule.value(f, "flip_pose_confirmed"), f["wrong"])].append(f)
    for (reason, confirmed, wrong), sel in sorted(groups.items(), key=str):
        print(f"  {reason} confirmed={confirmed} {'wrong' if wrong else 'right'}: {len(sel)}; quantiles 0 .1 .25 .5 .75 .9 1")
        for k in ("flip_frames", "flip_contradiction", "flip_held_s", "flip_confirmed_s", "flip_lasting_frames", "flip_lasting_contradiction"):
            print(f"    {k[5:]:22}", by_rule.quantiles([by_rule.value(f, k) for f in sel]))
