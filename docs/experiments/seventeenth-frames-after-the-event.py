#!/usr/bin/env python3
"""What the robot under test's frames said after its event, in one traced trial.

Reads the log of one `sim_team challenge` trial run with
`RUST_LOG=sim_team::world=trace,sim_team::challenge=debug,robot_agent::agent=trace`
(standard error) and prints, from the moment the simulator's truth trace first
shows the robot under test mirrored: how many of its frames scored both poses,
how many favoured its current (believed) pose and how many its mirror, the
median frame margin and mirror contrast of each, and on how many frames the
room's confidence led for either pose. For analysis only: the room awareness
never sees the truth trace.

    python3 docs/experiments/seventeenth-frames-after-the-event.py trial.log
"""
import re
import sys


def number(text):
    """A logged `Some(x)`, `x` or `None` as a float or None."""
    if text == "None":
        return None
    return float(text.replace("Some(", "").replace(")", ""))


def median(values):
    """The middle of the values (the upper one of an even count), None for none."""
    values = sorted(values)
    return values[len(values) // 2] if values else None


def main(path):
    """Print the summary of the trial logged at path."""
    subject = None
    event = None
    frames = []
    with open(path, encoding="utf-8", errors="replace") as log:
        for line in log:
            if subject is None:
                found = re.search(r"a trial starts .*subject=(\d+)", line)
                if found:
                    subject = int(found.group(1)) + 1  # players count from 1
                continue
            if event is None and "sim_team::world" in line and f"team=0 player={subject} " in line:
                if "mirrored=true" in line:
                    event = float(re.search(r" t=([\d.]+)", line).group(1))
            if "robot_agent::agent" in line and f"team=1 player={subject} " in line and " frame " in line:
                fields = dict(re.findall(r"(\w+)=(\S+)", line))
                frames.append(
                    (
                        float(fields["time_s"]),
                        number(fields["current"]),
                        number(fields["mirrored"]),
                        number(fields["frame_margin"]),
                        number(fields["mirror_contrast"]),
                    )
                )
    if subject is None or event is None:
        sys.exit(f"{path}: no trial start or no mirrored robot under test in the log")
    after = [f for f in frames if f[0] >= event]
    both = [f for f in after if f[3] is not None]
    current = [f for f in both if f[3] > 1]
    mirror = [f for f in both if f[3] < 1]
    print(f"player {subject}, mirrored from {event:.1f} s: {len(after)} frames, {len(both)} scored both poses")
    for name, group in (("current pose", current), ("mirror", mirror)):
        margin = median([f[3] for f in group])
        contrast = median([f[4] or 0.0 for f in group])
        times = None if margin is None else (margin if margin > 1 else 1 / margin)
        print(
            f"  favouring the {name}: {len(group)}, median {times and round(times, 2)} times"
            f" at a mirror contrast of {contrast and round(contrast, 2)}"
        )
    print(
        f"  the room's confidence led for the current pose on {sum(f[1] > f[2] for f in after)} frames,"
        f" for the mirror on {sum(f[2] > f[1] for f in after)}"
    )


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
