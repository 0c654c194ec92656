//! Recording and replay together.

use base64::Engine;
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

/// A GameController packet of a game that team `team` plays, state PLAYING.
fn gamecontroller_packet(team: u8) -> Vec<u8> {
    protocol::gamecontroller::ControlData::playing([team, team + 1])
        .to_bytes()
        .to_vec()
}

/// Runs an agent on frames, a verdict and GameController packets as the node
/// does, recording.
fn record_run(path: &Path, config: &AgentConfig) -> Vec<FrameResult> {
    let mut recorder = Recorder::create(path, config).unwrap();
    let mut agent = Agent::new(config.clone());
    let mut results = Vec::new();
    for k in 0..30u64 {
        let msg = frame(k);
        let time_ms = 1000 + k * 100;
        recorder.input(&msg, time_ms).unwrap();
        if let Some(r) = crate::agent::frame_result(&agent.handle(Event::Frame {
            msg,
            time_ms,
            wall_ms: time_ms,
        })) {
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
        if k == 20 {
            // The GameController: a packet for this game and a malformed one.
            for packet in [gamecontroller_packet(config.team), vec![0u8; 7]] {
                recorder.team_message(TeamEvent::GameController, &packet).unwrap();
                let _ = agent.handle(Event::GameController {
                    packet: &packet,
                    from: None,
                });
            }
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
    assert_eq!(report.team_events, 3);
    assert_eq!(
        (report.gamecontroller_packets, report.gamecontroller_ignored),
        (1, 1)
    );
    assert_eq!(report.results, results);
    assert_eq!(report.final_model_identical, Some(true));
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
    let (mut outlines, mut perceived, mut percepts) = (0usize, 0u64, 0u64);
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
        if m.channel.topic.ends_with("/result") {
            percepts += v["percepts"].as_u64().unwrap();
        }
        if m.channel.topic.ends_with("/tiles") {
            assert_eq!(schema.name, "foxglove.ImageAnnotations");
            for outline in v["points"].as_array().unwrap() {
                assert_eq!(outline["type"], 2, "a line loop");
                let corners = outline["points"].as_array().unwrap();
                assert!(corners.len() >= 3, "{outline}");
                for c in corners {
                    let (x, y) = (c["x"].as_f64().unwrap(), c["y"].as_f64().unwrap());
                    assert!(
                        (-1e-6..=64.0 + 1e-6).contains(&x) && (-1e-6..=48.0 + 1e-6).contains(&y),
                        "{c} off the image"
                    );
                }
                perceived += u64::from(outline["outline_color"]["g"] == 0.9);
                outlines += 1;
            }
        }
        *topics.entry(m.channel.topic.clone()).or_insert(0u32) += 1;
    }
    assert_eq!(topics["/room_awareness/config"], 1);
    assert_eq!(topics["/spl/team/3/robot/4/camera"], 30);
    assert_eq!(topics.len(), 8, "{topics:?}");
    assert_eq!(topics["/spl/team/3/robot/4/tiles"], 30);
    // The tiles in view outlined on the image, those with a histogram in green
    // (`sim_team`'s layout test checks rendered frames, where there are some).
    assert!(outlines > 0);
    assert_eq!(perceived, percepts, "{perceived} of {outlines}");
    assert_eq!(topics["/spl/team/3/robot/4/input"], 30);
    assert_eq!(topics["/spl/team/3/robot/4/pose"], 30);
    assert_eq!(topics["/spl/team/3/robot/4/result"], 30);
    assert_eq!(topics["/spl/team/3/robot/4/team"], 3);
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
                match (k.as_str(), v.as_object()) {
                    // A map of names to schemas (a property may be called `type`).
                    ("properties", Some(props)) => {
                        for (name, schema) in props {
                            unparsable(schema, &format!("{at}/properties/{name}"), found);
                        }
                    }
                    _ => unparsable(v, &format!("{at}/{k}"), found),
                }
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
    // The messages of a run (with and without a ball and a command), with raw
    // and with JPEG images.
    for images in [ImageFormat::Raw, ImageFormat::Jpeg] {
        let path = std::env::temp_dir().join(format!(
            "ra-record-foxglove-{}-{}.mcap",
            images.name(),
            std::process::id()
        ));
        let config = with_options(RecordOptions {
            images,
            ..RecordOptions::default()
        });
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

fn with_options(options: RecordOptions) -> AgentConfig {
    AgentConfig {
        record_options: options,
        ..AgentConfig::new(3, 4, RoomAwarenessParams::default())
    }
}

/// Each channel's schema name and message count.
fn channels(bytes: &[u8]) -> BTreeMap<String, (String, u32)> {
    let mut found = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        let schema = m
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        found.entry(m.channel.topic.clone()).or_insert((schema, 0)).1 += 1;
    }
    found
}

/// The compression of every chunk of an MCAP file.
fn chunk_compressions(bytes: &[u8]) -> std::collections::BTreeSet<String> {
    let summary = mcap::Summary::read(bytes).unwrap().expect("a summary");
    summary
        .chunk_indexes
        .iter()
        .map(|c| c.compression.clone())
        .collect()
}

#[test]
fn a_jpeg_recording_shows_the_camera_as_a_foxglove_compressed_image_and_replays_on_its_lossy_pixels() {
    let path = std::env::temp_dir().join(format!("ra-record-jpeg-{}.mcap", std::process::id()));
    let config = with_options(RecordOptions {
        images: ImageFormat::Jpeg,
        jpeg_quality: 20,
        ..RecordOptions::default()
    });
    let results = record_run(&path, &config);
    let bytes = std::fs::read(&path).unwrap();
    let found = channels(&bytes);
    assert_eq!(
        found["/spl/team/3/robot/4/camera"],
        ("foxglove.CompressedImage".into(), 30)
    );
    // Chunks are zstd unless told otherwise.
    assert_eq!(chunk_compressions(&bytes), ["zstd".to_string()].into());
    let mut first = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic.ends_with("/camera") && first.is_none() {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(v["format"], "jpeg");
            first = Some(B64.decode(v["data"].as_str().unwrap()).unwrap());
        }
    }
    let jpeg = first.unwrap();
    assert_eq!(&jpeg[..2], &[0xff, 0xd8], "a JPEG starts with SOI");
    let decoded = crate::image_files::decode_image(&jpeg, "the first frame").unwrap();
    assert_eq!((decoded.width, decoded.height), (64, 48));
    assert_ne!(decoded.data, frame(0).yuyv, "JPEG at quality 20 is lossy");
    let report = replay(&path, None).unwrap();
    assert!(report.recomputed);
    assert_eq!(report.images, ImageFormat::Jpeg);
    assert_eq!(report.frames, 30);
    assert_eq!(report.identical + report.different, 30);
    assert_eq!(report.results.len(), results.len());
    // The model learned again from the lossy pixels is another one (the
    // confidences of a model checked against what it just learned need not be).
    assert_eq!(report.final_model_identical, Some(false), "{report:?}");
    std::fs::remove_file(path).ok();
}

#[test]
fn a_recording_without_images_keeps_every_frames_result_and_replays_the_team_and_gamecontroller_messages() {
    let path = std::env::temp_dir().join(format!("ra-record-none-{}.mcap", std::process::id()));
    let config = with_options(RecordOptions {
        images: ImageFormat::None,
        compression: ChunkCompression::Lz4,
        ..RecordOptions::default()
    });
    let results = record_run(&path, &config);
    let bytes = std::fs::read(&path).unwrap();
    let found = channels(&bytes);
    assert!(!found.contains_key("/spl/team/3/robot/4/camera"), "{found:?}");
    assert_eq!(found["/spl/team/3/robot/4/result"].1, 30);
    assert_eq!(found["/spl/team/3/robot/4/input"].1, 30);
    assert_eq!(chunk_compressions(&bytes), ["lz4".to_string()].into());
    let report = replay(&path, None).unwrap();
    assert!(!report.recomputed);
    assert_eq!(report.images, ImageFormat::None);
    assert_eq!((report.recorded_frames, report.frames), (30, 0));
    assert_eq!((report.identical, report.different), (0, 0));
    assert_eq!(report.final_model_identical, None);
    // The recorded results, as they were; the messages from outside fed again.
    assert_eq!(report.results, results);
    assert_eq!(report.team_events, 3);
    assert_eq!(
        (report.gamecontroller_packets, report.gamecontroller_ignored),
        (1, 1)
    );
    std::fs::remove_file(path).ok();
}

#[test]
fn a_recording_keeps_every_nth_image_only_and_is_that_much_smaller() {
    let dir = std::env::temp_dir();
    let every = dir.join(format!("ra-record-every1-{}.mcap", std::process::id()));
    let fourth = dir.join(format!("ra-record-every4-{}.mcap", std::process::id()));
    // Uncompressed, so that the sizes compare the images kept.
    let uncompressed = RecordOptions {
        compression: ChunkCompression::None,
        ..RecordOptions::default()
    };
    record_run(&every, &with_options(uncompressed));
    let results = record_run(
        &fourth,
        &with_options(RecordOptions {
            image_every: 4,
            ..uncompressed
        }),
    );
    let (all, some) = (std::fs::read(&every).unwrap(), std::fs::read(&fourth).unwrap());
    // Frames 0, 4, ..., 28.
    assert_eq!(
        channels(&some)["/spl/team/3/robot/4/camera"],
        ("foxglove.RawImage".into(), 8)
    );
    assert_eq!(channels(&all)["/spl/team/3/robot/4/camera"].1, 30);
    assert_eq!(chunk_compressions(&some), ["".to_string()].into());
    assert!(
        some.len() * 2 < all.len(),
        "{} against {} bytes",
        some.len(),
        all.len()
    );
    let report = replay(&fourth, None).unwrap();
    assert!(!report.recomputed);
    assert_eq!((report.image_every, report.recorded_frames), (4, 30));
    assert_eq!(report.results, results);
    std::fs::remove_file(every).ok();
    std::fs::remove_file(fourth).ok();
}

#[test]
fn a_recording_refuses_a_jpeg_quality_outside_1_to_100() {
    let path = std::env::temp_dir().join(format!("ra-record-q0-{}.mcap", std::process::id()));
    let config = with_options(RecordOptions {
        images: ImageFormat::Jpeg,
        jpeg_quality: 0,
        ..RecordOptions::default()
    });
    let e = Recorder::create(&path, &config).err().expect("quality 0 refused");
    assert!(e.to_string().contains("1 to 100"), "{e}");
}

#[test]
fn a_jpeg_image_keeps_the_frames_colours() {
    let path = std::env::temp_dir().join(format!("ra-record-colours-{}.mcap", std::process::id()));
    let config = with_options(RecordOptions {
        images: ImageFormat::Jpeg,
        jpeg_quality: 90,
        ..RecordOptions::default()
    });
    // A smooth image: luma rising to the right, blue-difference downwards,
    // red-difference to the right.
    let mut msg = frame(0);
    let (w, h) = (msg.width as usize, msg.height as usize);
    for v in 0..h {
        for pair in 0..w / 2 {
            let i = (v * w + pair * 2) * 2;
            // Within RGB's gamut, so that the decoder's RGB keeps them.
            let y = (60 + pair * 4) as u8;
            msg.yuyv[i..i + 4].copy_from_slice(&[y, (110 + v) as u8, y, (150 - pair) as u8]);
        }
    }
    let mut recorder = Recorder::create(&path, &config).unwrap();
    recorder.input(&msg, 1000).unwrap();
    let agent = Agent::new(config.clone());
    recorder.finish(agent.room_awareness()).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let camera = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .find(|m| m.channel.topic.ends_with("/camera"))
        .expect("a camera message");
    let v: serde_json::Value = serde_json::from_slice(&camera.data).unwrap();
    let jpeg = B64.decode(v["data"].as_str().unwrap()).unwrap();
    let decoded = crate::image_files::decode_image(&jpeg, "the frame").unwrap();
    let worst = decoded
        .data
        .iter()
        .zip(&msg.yuyv)
        .map(|(a, b)| a.abs_diff(*b))
        .max()
        .unwrap();
    assert!(worst <= 6, "a byte off by {worst}");
    std::fs::remove_file(path).ok();
}
