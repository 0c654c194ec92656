"""Reads a robot agent's recording with the official Python `mcap` library (and
its zstd and lz4 decompressors) and validates every message against the JSON
Schema its channel names, with the `jsonschema` package: as a team's own
Python tooling would meet the file. The Foxglove message types must carry the
fields the official @foxglove/schemas define for them.

Usage: python check_recording.py FILE...   (prints one line per file; exit 1 on any fault)
"""

import json
import sys

import jsonschema
from mcap.reader import make_reader

# The fields of the official Foxglove schemas (https://docs.foxglove.dev/docs/visualization/message-schemas).
FOXGLOVE_FIELDS = {
    "foxglove.RawImage": {"timestamp", "frame_id", "width", "height", "encoding", "step", "data"},
    "foxglove.CompressedImage": {"timestamp", "frame_id", "data", "format"},
    "foxglove.ImageAnnotations": {"circles", "points", "texts"},
    "foxglove.PoseInFrame": {"timestamp", "frame_id", "pose"},
}


def check(path):
    faults = []
    counts = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        compressions = sorted({c.compression for c in summary.chunk_indexes})
        validators = {}
        for schema, channel, message in reader.iter_messages():
            if schema is None or schema.encoding != "jsonschema" or channel.message_encoding != "json":
                faults.append(f"{channel.topic}: not JSON with a JSON Schema")
                continue
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            value = json.loads(message.data)
            for error in validators[schema.id].iter_errors(value):
                faults.append(f"{channel.topic}: {error.message}")
            missing = FOXGLOVE_FIELDS.get(schema.name, set()) - set(value)
            if missing:
                faults.append(f"{channel.topic}: {schema.name} without {sorted(missing)}")
            counts[schema.name] = counts.get(schema.name, 0) + 1
    for fault in faults[:20]:
        print(f"{path}: {fault}")
    total = sum(counts.values())
    print(f"{path}: {total} messages, chunks {','.join(compressions) or 'none'}, "
          f"{len(faults)} faults, " + " ".join(f"{k}={v}" for k, v in sorted(counts.items())))
    return not faults


if __name__ == "__main__":
    ok = all([check(p) for p in sys.argv[1:]])
    sys.exit(0 if ok else 1)
