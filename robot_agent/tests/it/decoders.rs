//! Every decoder of outside input (model files, configuration files, camera frames,
//! image files) returns a value or a typed error for any input: it never panics,
//! hangs or allocates without bound. Random bytes and mutations of a valid input.
//!
//! `FUZZ_CASES=1000000 cargo test --release -p robot_agent --test it decoders`
//! runs a million inputs per decoder (`scripts/fuzz-long` does it for every
//! decoder and prints the counts); CI runs the default 2000.

use proptest::prelude::*;
use protocol::testkit::{fuzz, mutations};
use robot_agent::histogram::BINS;
use robot_agent::model::{BackgroundModel, TileStats};
use robot_agent::params::{RoomAwarenessParams, DEFAULT_CONFIG_TOML};
use robot_agent::tiles::TileParams;
use robot_agent::yuyv::YuyvImage;

fn small_model() -> BackgroundModel {
    let mut m = BackgroundModel::new(&TileParams::default());
    let mut mean = [0.0f32; BINS];
    mean[3] = 1.0;
    m.set_tile(
        7,
        TileStats {
            count: 4,
            mean,
            variance: [0.01; BINS],
        },
    );
    m.set_carpet(Some([90.0, 110.0, 100.0]));
    m
}

#[test]
fn the_model_file_decoder_returns_a_model_or_an_error_for_any_bytes() {
    let valid = small_model().to_bytes();
    fuzz("model file", mutations(valid, 4096), |bytes| {
        if let Ok(m) = BackgroundModel::from_bytes(&bytes) {
            // What it accepts is a model one can use.
            prop_assert!(m.tiles().iter().all(|t| t.mean.iter().all(|v| v.is_finite())));
        }
        Ok(())
    });
}

#[test]
fn the_configuration_decoder_returns_parameters_or_an_error_for_any_text() {
    let valid = DEFAULT_CONFIG_TOML.as_bytes().to_vec();
    fuzz("configuration file", mutations(valid, 512), |bytes| {
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(p) = RoomAwarenessParams::from_toml(&text, "fuzz.toml") {
            // What it accepts passed validation.
            prop_assert!(p.validate().is_ok());
        }
        Ok(())
    });
}

#[test]
fn the_camera_frame_decoder_accepts_exactly_the_sizes_that_fit() {
    fuzz(
        "camera frame",
        (0u32..2000, 0u32..2000, 0usize..20_000),
        |(w, h, len)| {
            let data = vec![128u8; len];
            match YuyvImage::new(w, h, &data) {
                Ok(img) => prop_assert_eq!(img.width() as usize * img.height() as usize * 2, len),
                Err(_) => prop_assert!(
                    w % 2 == 1
                        || w as usize * h as usize * 2 != len
                        || w == 0
                        || h == 0
                        || w > robot_agent::yuyv::MAX_SIDE
                        || h > robot_agent::yuyv::MAX_SIDE
                ),
            }
            Ok(())
        },
    );
}

#[test]
fn the_image_file_decoder_returns_an_image_or_an_error_for_any_bytes() {
    // A valid 6x4 PNG to mutate.
    let mut png = Vec::new();
    image::RgbImage::from_fn(6, 4, |x, y| image::Rgb([x as u8 * 40, y as u8 * 60, 90]))
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .expect("encodes");
    fuzz("image file", mutations(png, 512), |bytes| {
        if let Ok(img) = robot_agent::image_files::decode_image(&bytes, "fuzz.png") {
            prop_assert_eq!(img.data.len(), img.width as usize * img.height as usize * 2);
        }
        Ok(())
    });
}

/// A short valid recording (two frames of a tiny image).
fn small_recording() -> Vec<u8> {
    use robot_agent::agent::{frame_result, Agent, AgentConfig, Event};
    use robot_agent::record::Recorder;
    let path = std::env::temp_dir().join(format!("ra-fuzz-recording-{}.mcap", std::process::id()));
    let config = AgentConfig::new(2, 3, RoomAwarenessParams::default());
    let mut recorder = Recorder::create(&path, &config).expect("the recording");
    let mut agent = Agent::new(config);
    for k in 0..2u64 {
        let msg = protocol::FrameInputMsg {
            tick: k + 1,
            width: 8,
            height: 4,
            yuyv: vec![100; 64],
            pose: protocol::Pose::default(),
            spread: 0.1,
            reflection_share: 0.0,
            heading_spread: 0.1,
            head_yaw: 0.0,
            head_pitch: 0.0,
            odometry_rotation: 0.0,
            torso_roll: 0.0,
            torso_pitch: 0.0,
            localization_reset: false,
            fallen: false,
            penalised: false,
            occluders: Vec::new(),
            ball: None,
        };
        recorder.input(&msg, 100 * k).expect("the recording");
        if let Some(r) = frame_result(&agent.handle(Event::Frame {
            msg,
            time_ms: 100 * k,
            wall_ms: 100 * k,
        })) {
            recorder
                .result(&r, 100 * k, agent.last_output(), agent.room_awareness())
                .expect("the recording");
        }
    }
    recorder.finish(agent.room_awareness()).expect("the recording");
    let bytes = std::fs::read(&path).expect("the recording");
    std::fs::remove_file(path).ok();
    bytes
}

#[test]
fn the_recording_reader_replays_or_returns_an_error_for_any_bytes() {
    let valid = small_recording();
    assert_eq!(
        robot_agent::record::replay_bytes(&valid, None).unwrap().identical,
        2
    );
    let len = valid.len() + 64;
    fuzz("recording", mutations(valid, len), |bytes| {
        let _ = robot_agent::record::replay_bytes(&bytes, None);
        Ok(())
    });
}
