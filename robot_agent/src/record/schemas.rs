//! The JSON Schema of each channel, as Foxglove's parser takes it.

use serde_json::json;

/// Fields a message may leave out (they are then absent, never null).
const OPTIONAL_FIELDS: [&str; 3] = ["ball", "command", "look_at"];

/// A channel's schema as Foxglove's JSON-schema parser takes it: one type per
/// field (no `["object", "null"]`), every enum typed, the fields every message
/// has listed as required.
fn object(title: &str, description: &str, properties: serde_json::Value) -> serde_json::Value {
    let required: Vec<&String> = properties
        .as_object()
        .map(|p| {
            p.keys()
                .filter(|k| !OPTIONAL_FIELDS.contains(&k.as_str()))
                .collect()
        })
        .unwrap_or_default();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn timestamp() -> serde_json::Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}})
}

fn colour() -> serde_json::Value {
    json!({"type": "object", "properties": {
        "r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}})
}

/// The JSON Schema of each channel, by schema name.
pub fn schemas() -> Vec<(&'static str, serde_json::Value)> {
    let pose = json!({"type": "object", "properties": {
        "x": {"type": "number", "description": "metres, team frame (own goal at -x)"},
        "y": {"type": "number"},
        "theta": {"type": "number", "description": "radians"}}});
    vec![
        (
            "room_awareness.Config",
            object(
                "room_awareness.Config",
                "The agent's team, player and room-awareness parameters",
                json!({
                    "team": {"type": "integer"}, "player": {"type": "integer"},
                    "params_toml": {"type": "string", "description": "robot_agent print-config format"},
                    "status_interval_ms": {"type": "integer"}, "model_interval_ms": {"type": "integer"},
                    "images": {"type": "string", "enum": ["raw", "jpeg", "none"],
                        "description": "what the camera channel holds"},
                    "image_every": {"type": "integer", "minimum": 1,
                        "description": "the image of every n-th frame only"}}),
            ),
        ),
        (
            "foxglove.RawImage",
            object(
                "foxglove.RawImage",
                "The top camera's image, YUYV 4:2:2",
                json!({
                    "timestamp": timestamp(), "frame_id": {"type": "string"},
                    "width": {"type": "integer"}, "height": {"type": "integer"},
                    "encoding": {"type": "string"}, "step": {"type": "integer"},
                    "data": {"type": "string", "contentEncoding": "base64"}}),
            ),
        ),
        (
            "foxglove.CompressedImage",
            object(
                "foxglove.CompressedImage",
                "The top camera's image, JPEG",
                json!({
                    "timestamp": timestamp(), "frame_id": {"type": "string"},
                    "data": {"type": "string", "contentEncoding": "base64"},
                    "format": {"type": "string", "description": "jpeg"}}),
            ),
        ),
        (
            "foxglove.ImageAnnotations",
            object(
                "foxglove.ImageAnnotations",
                "The tiles in view on the camera image: green with a histogram this frame, grey without",
                json!({
                    "circles": {"type": "array", "items": {"type": "object", "properties": {}}},
                    "points": {"type": "array", "items": {"type": "object", "properties": {
                        "timestamp": timestamp(),
                        "type": {"type": "integer", "description": "2: LINE_LOOP"},
                        "points": {"type": "array", "items": {"type": "object", "properties": {
                            "x": {"type": "number"}, "y": {"type": "number"}}}},
                        "outline_color": colour(),
                        "outline_colors": {"type": "array", "items": colour()},
                        "fill_color": colour(),
                        "thickness": {"type": "number"}}}},
                    "texts": {"type": "array", "items": {"type": "object", "properties": {}}}}),
            ),
        ),
        (
            "room_awareness.FrameInput",
            object(
                "room_awareness.FrameInput",
                "A frame's input without its image (protocol::FrameInputMsg)",
                json!({
                    "time_ms": {"type": "integer", "description": "robot clock at capture"},
                    "wall_ms": {"type": "integer", "description": "the robot's wall clock at capture"},
                    "tick": {"type": "integer"}, "width": {"type": "integer"}, "height": {"type": "integer"},
                    "pose": pose, "spread": {"type": "number"}, "reflection_share": {"type": "number"},
                    "heading_spread": {"type": "number"}, "head_yaw": {"type": "number"},
                    "head_pitch": {"type": "number"}, "odometry_rotation": {"type": "number"},
                    "torso_roll": {"type": "number"}, "torso_pitch": {"type": "number"},
                    "localization_reset": {"type": "boolean"},
                    "fallen": {"type": "boolean"}, "penalised": {"type": "boolean"},
                    "occluders": {"type": "array", "items": {"type": "object", "properties": {
                        "u0": {"type": "integer"}, "v0": {"type": "integer"},
                        "u1": {"type": "integer"}, "v1": {"type": "integer"}}}},
                    "ball": {"type": "object", "description": "absent when the robot sees no ball", "properties": {
                        "relative": {"type": "array", "items": {"type": "number"}},
                        "field": {"type": "array", "items": {"type": "number"}},
                        "age_ms": {"type": "integer"}, "confidence": {"type": "number"}}}}),
            ),
        ),
        (
            "foxglove.PoseInFrame",
            object(
                "foxglove.PoseInFrame",
                "The believed pose on the field",
                json!({
                    "timestamp": timestamp(), "frame_id": {"type": "string"},
                    "pose": {"type": "object", "properties": {
                        "position": {"type": "object", "properties": {
                            "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
                        "orientation": {"type": "object", "properties": {
                            "x": {"type": "number"}, "y": {"type": "number"},
                            "z": {"type": "number"}, "w": {"type": "number"}}}}}}),
            ),
        ),
        (
            "room_awareness.FrameResult",
            object(
                "room_awareness.FrameResult",
                "What the room awareness made of a frame",
                json!({
                    "time_ms": {"type": "integer"}, "tick": {"type": "integer"},
                    "confidence_current": {"type": "number"}, "confidence_mirrored": {"type": "number"},
                    "command": {"type": "string", "enum": ["FlipPose", "PurgeReflection", "ResetOrientation"],
                        "description": "absent when there is none"},
                    "trained": {"type": "boolean"}, "view_centre_deg": {"type": "number"},
                    "percepts": {"type": "integer"},
                    "look_at": {"type": "object", "description": "the glance asked for (active gaze): head yaw and pitch, radians, held hold_s seconds; absent when there is none",
                        "properties": {"yaw": {"type": "number"}, "pitch": {"type": "number"}, "hold_s": {"type": "number"}},
                        "required": ["yaw", "pitch", "hold_s"], "additionalProperties": false}}),
            ),
        ),
        (
            "room_awareness.TeamEvent",
            object(
                "room_awareness.TeamEvent",
                "A message from the team server or the GameController as received",
                json!({
                    "time_ms": {"type": "integer", "description": "the latest frame's time"},
                    "event": {"type": "string", "enum": ["model_reply", "no_model", "merged_delta", "verdict",
                        "server_present", "server_absent", "game_controller", "team_part"]},
                    "data": {"type": "string", "contentEncoding": "base64",
                        "description": "protocol envelope (bincode) or GameController packet"}}),
            ),
        ),
        (
            "room_awareness.Model",
            object(
                "room_awareness.Model",
                "The background model",
                json!({
                    "time_ms": {"type": "integer"}, "known_tiles": {"type": "integer"},
                    "model": {"type": "string", "contentEncoding": "base64",
                        "description": "robot_agent model file (RAWM)"}}),
            ),
        ),
    ]
}
