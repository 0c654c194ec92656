//! Recording and replay together.

use std::collections::BTreeMap;
use std::path::Path;

use protocol::{Body, Envelope, FrameInputMsg, FrameResult, Pose, Rect, Verdict};

use super::*;
use crate::agent::{Agent, AgentConfig, Event};
use crate::params::RoomAwarenessParams;

fn frame(k: u64) -> FrameInputMsg {
    let (w, h) = (64u32, 48u32);
    let yuyv: Vec<u8> = (0..w * h * 2)
        .map(|i| ((i as u64 * 7 + k * 13) % 251) as u8)
        .collect();
    FrameInputMsg {
        tick: k + 1,
        width: w,
        height: h,
        yuyv,
        pose: Pose {
            x: -3.0,
            y: -3.5,
            theta: 1.5,
        },
        spread: 0.1,
        reflection_share: 0.0,
        heading_spread: 0.05,
        head_yaw: (k as f32 * 0.1).sin(),
        head_pitch: 0.1,
        odometry_rotation: 0.0,
        torso_roll: 0.0,
        torso_pitch: 0.0,
        localization_reset: false,
        fallen: false,
        penalised: false,
        occluders: vec![Rect {
            u0: 1,
            v0: 2,
            u1: 10,
            v1: 20,
        }],
        ball: None,
    }
}

/// Runs an agent on frames and a verdict as the node does, recording.
fn record_run(path: &Path, config: &AgentConfig) -> Vec<FrameResult> {
    let mut recorder = Recorder::create(path, config).unwrap();
    let mut agent = Agent::new(config.clone());
    let mut results = Vec::new();
    for k in 0..30u64 {
        let msg = frame(k);
        let time_ms = 1000 + k * 100;
        recorder.input(&msg, time_ms).unwrap();
        if let Some(r) = crate::agent::frame_result(&agent.handle(Event::Frame { msg, time_ms })) {
            recorder
                .result(&r, time_ms, agent.last_output(), agent.room_awareness())
                .unwrap();
            results.push(r);
        }
        if k == 10 {
            let verdict = Envelope::new(
                config.team,
                0,
                1,
                Body::Verdict(Verdict {
                    player: config.player,
                    ball: protocol::BallCheck::Unknown,
                    model_mirrored: false,
                    mirrored_support: 0.7,
                    ball_time_ms: 1500,
                }),
            );
            let bytes = protocol::encode(&verdict).unwrap();
            recorder.team_message(TeamEvent::Verdict, &bytes).unwrap();
            let _ = agent.handle(Event::Verdict(&bytes));
        }
    }
    recorder.finish(agent.room_awareness()).unwrap();
    results
}

#[test]
fn a_recording_replays_through_the_agent_to_the_same_result_for_every_frame() {
    let path = std::env::temp_dir().join(format!("ra-record-{}.mcap", std::process::id()));
    let config = AgentConfig::new(3, 4, RoomAwarenessParams::default());
    let results = record_run(&path, &config);
    let report = replay(&path, None).unwrap();
    assert_eq!((report.team, report.player), (3, 4));
    assert_eq!(report.frames, 30);
    assert_eq!(report.identical, 30, "{report:?}");
    assert_eq!(report.different, 0);
    assert_eq!(report.team_events, 1);
    assert_eq!(report.results, results);
    // Other parameters give other results, and the replay says where.
    let mut other = RoomAwarenessParams::default();
    other.filter.particles = 40;
    other.filter.seed ^= 0x5eed;
    let tuned = replay(&path, Some(&other)).unwrap();
    assert_eq!(tuned.frames, 30);
    assert!(tuned.different > 0, "{tuned:?}");
    assert!(tuned.first_different_tick.is_some());
    std::fs::remove_file(path).ok();
}

#[test]
fn a_recording_names_a_schema_for_every_channel_and_the_camera_is_a_foxglove_raw_image() {
    let path = std::env::temp_dir().join(format!("ra-record-schemas-{}.mcap", std::process::id()));
    let config = AgentConfig::new(3, 4, RoomAwarenessParams::default());
    record_run(&path, &config);
    let bytes = std::fs::read(&path).unwrap();
    let mut topics = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().expect("a schema");
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(m.channel.message_encoding, "json");
        let _: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        if m.channel.topic.ends_with("/camera") {
            assert_eq!(schema.name, "foxglove.RawImage");
            assert_eq!(v["encoding"], "yuyv");
            assert_eq!(v["step"], 128);
        }
        *topics.entry(m.channel.topic.clone()).or_insert(0u32) += 1;
    }
    assert_eq!(topics["/room_awareness/config"], 1);
    assert_eq!(topics["/spl/team/3/robot/4/camera"], 30);
    assert_eq!(topics.len(), 7, "{topics:?}");
    assert_eq!(topics["/spl/team/3/robot/4/input"], 30);
    assert_eq!(topics["/spl/team/3/robot/4/pose"], 30);
    assert_eq!(topics["/spl/team/3/robot/4/result"], 30);
    assert_eq!(topics["/spl/team/3/robot/4/team"], 1);
    // At the start and at the end.
    assert_eq!(topics["/spl/team/3/robot/4/model"], 2);
    std::fs::remove_file(path).ok();
}

/// What Foxglove Studio's JSON-schema parser refuses, anywhere in `schema`.
fn unparsable(schema: &serde_json::Value, at: &str, found: &mut Vec<String>) {
    match schema {
        serde_json::Value::Object(map) => {
            if map.get("type").is_some_and(|t| !t.is_string()) {
                found.push(format!("{at}: a type that is not one string"));
            }
            if let Some(e) = map.get("enum") {
                if !map.get("type").is_some_and(|t| t.is_string()) {
                    found.push(format!("{at}: an enum without a type"));
                }
                if e.as_array().is_some_and(|v| v.iter().any(|x| x.is_null())) {
                    found.push(format!("{at}: null in an enum"));
                }
            }
            if let Some(props) = map.get("properties").and_then(|p| p.as_object()) {
                if let Some(req) = map.get("required").and_then(|r| r.as_array()) {
                    for r in req {
                        if !r.as_str().is_some_and(|k| props.contains_key(k)) {
                            found.push(format!("{at}: required {r} is no property"));
                        }
                    }
                }
            }
            for (k, v) in map {
                unparsable(v, &format!("{at}/{k}"), found);
            }
        }
        serde_json::Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                unparsable(v, &format!("{at}/{i}"), found);
            }
        }
        _ => {}
    }
}

fn has_null(v: &serde_json::Value) -> bool {
    match v {
        serde_json::Value::Null => true,
        serde_json::Value::Object(m) => m.values().any(has_null),
        serde_json::Value::Array(a) => a.iter().any(has_null),
        _ => false,
    }
}

#[test]
fn every_channels_schema_is_one_foxglove_parses_and_every_message_has_its_required_fields_and_no_null() {
    let mut found = Vec::new();
    for (name, schema) in schemas() {
        unparsable(&schema, name, &mut found);
        assert!(
            schema["required"].as_array().is_some_and(|r| !r.is_empty()),
            "{name}"
        );
    }
    assert!(found.is_empty(), "{found:#?}");
    // The messages of a run (with and without a ball and a command).
    let path = std::env::temp_dir().join(format!("ra-record-foxglove-{}.mcap", std::process::id()));
    let config = AgentConfig::new(3, 4, RoomAwarenessParams::default());
    record_run(&path, &config);
    let bytes = std::fs::read(&path).unwrap();
    let mut checked = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema: serde_json::Value =
            serde_json::from_slice(&m.channel.schema.as_ref().expect("a schema").data).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        assert!(!has_null(&v), "{}: a null in {v}", m.channel.topic);
        for r in schema["required"].as_array().unwrap() {
            let r = r.as_str().unwrap();
            assert!(v.get(r).is_some(), "{}: no {r} in {v}", m.channel.topic);
        }
        checked += 1;
    }
    assert!(checked > 100, "{checked} messages");
    std::fs::remove_file(path).ok();
}

#[test]
fn log_times_are_dates_on_the_robots_wall_clock_once_it_is_known_and_keep_the_frames_spacing() {
    let path = std::env::temp_dir().join(format!("ra-record-wall-{}.mcap", std::process::id()));
    let config = AgentConfig::new(3, 4, RoomAwarenessParams::default());
    let mut recorder = Recorder::create(&path, &config).unwrap();
    // 2027-01-15 on the robot's wall clock at frame time 1 s.
    let wall_at_first = 1_800_000_001_000u64;
    for k in 0..3u64 {
        let time_ms = 1000 + 100 * k;
        recorder.set_wall_clock(time_ms, wall_at_first + 100 * k + 7 * k);
        recorder.input(&frame(k), time_ms).unwrap();
    }
    recorder
        .finish(&crate::pipeline::RoomAwareness::new(&config.params))
        .unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let inputs: Vec<(u64, serde_json::Value)> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic.ends_with("/input"))
        .map(|m| (m.log_time, serde_json::from_slice(&m.data).unwrap()))
        .collect();
    assert_eq!(inputs.len(), 3);
    for (k, (log_time, record)) in inputs.iter().enumerate() {
        // The first call fixes the offset; later wall clocks (a clock that
        // drifted) do not move the frames apart.
        assert_eq!(*log_time, (wall_at_first + 100 * k as u64) * 1_000_000);
        // The record itself stays on the frames' clock (replay uses it).
        assert_eq!(record["time_ms"], 1000 + 100 * k as u64);
    }
}
