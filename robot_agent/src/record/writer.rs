//! Writing one agent's recording ([`Recorder`]).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use base64::Engine;
use protocol::{FrameInputMsg, FrameResult};
use serde_json::json;

use super::records::*;
use super::{schemas, ImageFormat, RecordOptions, B64};
use crate::agent::AgentConfig;
use crate::pipeline::{FrameOutput, RoomAwareness};

/// Frame time between model snapshots in a recording, seconds.
const MODEL_EVERY_S: f64 = 10.0;

#[derive(Clone, Copy)]
enum Channel {
    Config,
    Camera,
    Tiles,
    Input,
    Pose,
    Result,
    Team,
    Model,
}

/// Writes one agent's recording.
pub struct Recorder {
    writer: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    time_ms: u64,
    next_model_s: f64,
    options: RecordOptions,
    /// Frames recorded so far.
    frames: u64,
    /// The latest frame's stamp if it kept its image and the robot stood
    /// (its tiles are drawn on it).
    annotate: Option<serde_json::Value>,
    /// The JPEG bytes and the camera message of the latest frame (kept to
    /// reuse).
    jpeg: Vec<u8>,
    camera: Vec<u8>,
    /// The robot's wall clock minus its frames' clock, ms, once known
    /// ([`Recorder::set_wall_clock`]): log times are then dates.
    wall_offset_ms: Option<u64>,
}

/// A YUYV frame as the JPEG encoder reads it: a row of Y, Cb, Cr per pixel,
/// each pair's chroma given to both of its pixels.
struct Yuyv<'a> {
    data: &'a [u8],
    width: u16,
    height: u16,
}

impl jpeg_encoder::ImageBuffer for Yuyv<'_> {
    fn get_jpeg_color_type(&self) -> jpeg_encoder::JpegColorType {
        jpeg_encoder::JpegColorType::Ycbcr
    }

    fn width(&self) -> u16 {
        self.width
    }

    fn height(&self) -> u16 {
        self.height
    }

    fn fill_buffers(&self, y: u16, buffers: &mut [Vec<u8>; 4]) {
        let row = usize::from(self.width) * 2;
        let start = usize::from(y) * row;
        let Some(pixels) = self.data.get(start..start + row) else {
            return;
        };
        for q in pixels.chunks_exact(4) {
            buffers[0].extend_from_slice(&[q[0], q[2]]);
            buffers[1].extend_from_slice(&[q[1], q[1]]);
            buffers[2].extend_from_slice(&[q[3], q[3]]);
        }
    }
}

fn ns(time_ms: u64) -> u64 {
    time_ms.saturating_mul(1_000_000)
}

impl Recorder {
    /// Creates the file and writes the configuration; what is kept of the
    /// camera and how chunks are compressed: `config.record_options`.
    pub fn create(path: &Path, config: &AgentConfig) -> anyhow::Result<Self> {
        let options = config.record_options;
        if !(1..=100).contains(&options.jpeg_quality) {
            anyhow::bail!("JPEG quality {} is not within 1 to 100", options.jpeg_quality);
        }
        let file =
            File::create(path).with_context(|| format!("cannot create the recording {}", path.display()))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(options.compression.mcap())
            .profile("")
            .create(BufWriter::new(file))
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let (t, p) = (config.team, config.player);
        let prefix = format!("/spl/team/{t}/robot/{p}");
        let mut channels = BTreeMap::new();
        let camera_schema = match options.images {
            ImageFormat::Jpeg => "foxglove.CompressedImage",
            _ => "foxglove.RawImage",
        };
        let mut topics: Vec<(&'static str, String, &str)> = vec![
            ("config", "/room_awareness/config".into(), "room_awareness.Config"),
            ("camera", format!("{prefix}/camera"), camera_schema),
            ("tiles", format!("{prefix}/tiles"), "foxglove.ImageAnnotations"),
            ("input", format!("{prefix}/input"), "room_awareness.FrameInput"),
            ("pose", format!("{prefix}/pose"), "foxglove.PoseInFrame"),
            ("result", format!("{prefix}/result"), "room_awareness.FrameResult"),
            ("team", format!("{prefix}/team"), "room_awareness.TeamEvent"),
            ("model", format!("{prefix}/model"), "room_awareness.Model"),
        ];
        if options.images == ImageFormat::None {
            topics.retain(|(key, _, _)| *key != "camera" && *key != "tiles");
        }
        // Only the schemas a channel uses.
        let mut schema_ids = BTreeMap::new();
        for (name, schema) in schemas() {
            if topics.iter().any(|(_, _, s)| *s == name) {
                let id = writer
                    .add_schema(name, "jsonschema", schema.to_string().as_bytes())
                    .map_err(|e| anyhow!("{e}"))?;
                schema_ids.insert(name, id);
            }
        }
        for (key, topic, schema) in topics {
            let schema_id = schema_ids.get(schema).copied().unwrap_or(0);
            let id = writer
                .add_channel(schema_id, &topic, "json", &BTreeMap::new())
                .map_err(|e| anyhow!("{e}"))?;
            channels.insert(key, id);
        }
        let mut r = Self {
            writer,
            path: path.to_path_buf(),
            channels,
            sequence: 0,
            time_ms: 0,
            next_model_s: f64::NEG_INFINITY,
            options,
            frames: 0,
            annotate: None,
            jpeg: Vec::new(),
            camera: Vec::new(),
            wall_offset_ms: None,
        };
        let c = ConfigRecord {
            team: t,
            player: p,
            params_toml: config.params.to_toml(),
            status_interval_ms: config.status_interval.as_millis() as u64,
            model_interval_ms: config.model_interval.as_millis() as u64,
            images: options.images,
            image_every: options.image_every.max(1),
        };
        r.write(Channel::Config, 0, &serde_json::to_vec(&c)?)?;
        Ok(r)
    }

    /// The robot's wall clock (`wall_ms`, as its messages carry it) at frame
    /// time `time_ms`: from the first call on, every log time is the frame's
    /// time on the robot's wall clock (a date in Foxglove, not 1970), shifted
    /// by the same offset so that they keep the frames' order and spacing. The
    /// records' own `time_ms` stay on the frames' clock.
    pub fn set_wall_clock(&mut self, time_ms: u64, wall_ms: u64) {
        if self.wall_offset_ms.is_none() && wall_ms >= time_ms {
            self.wall_offset_ms = Some(wall_ms - time_ms);
        }
    }

    /// A frame time as a log time, ns.
    fn log_ns(&self, time_ms: u64) -> u64 {
        ns(time_ms.saturating_add(self.wall_offset_ms.unwrap_or(0)))
    }

    fn write(&mut self, channel: Channel, time_ms: u64, data: &[u8]) -> anyhow::Result<()> {
        let key = match channel {
            Channel::Config => "config",
            Channel::Camera => "camera",
            Channel::Tiles => "tiles",
            Channel::Input => "input",
            Channel::Pose => "pose",
            Channel::Result => "result",
            Channel::Team => "team",
            Channel::Model => "model",
        };
        let channel_id = self
            .channels
            .get(key)
            .copied()
            .ok_or_else(|| anyhow!("no channel {key}"))?;
        self.sequence = self.sequence.wrapping_add(1);
        let log_time = self.log_ns(time_ms);
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time,
                    publish_time: log_time,
                },
                data,
            )
            .map_err(|e| anyhow!("{}: {e}", self.path.display()))
    }

    /// A frame as received: its image on the camera channel (raw or JPEG, if
    /// this frame keeps one), the rest on the input channel, the believed pose.
    pub fn input(&mut self, msg: &FrameInputMsg, time_ms: u64) -> anyhow::Result<()> {
        self.time_ms = time_ms;
        let at = self.log_ns(time_ms);
        let stamp = json!({"sec": at / 1_000_000_000, "nsec": at % 1_000_000_000});
        let keep = self.options.keeps_image(self.frames);
        self.frames += 1;
        self.annotate = (keep && !msg.fallen).then(|| stamp.clone());
        if keep {
            // Written by hand: the image's base64 straight into the message,
            // without a JSON value of it or escaping (base64 needs none).
            let mut camera = std::mem::take(&mut self.camera);
            camera.clear();
            let (sec, nsec) = (at / 1_000_000_000, at % 1_000_000_000);
            let pixels = match self.options.images {
                ImageFormat::Jpeg => {
                    self.encode_jpeg(msg)?;
                    camera.extend_from_slice(
                        format!(
                            r#"{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"frame_id":"camera_top","format":"jpeg","data":""#
                        )
                        .as_bytes(),
                    );
                    &self.jpeg[..]
                }
                _ => {
                    camera.extend_from_slice(
                        format!(
                            r#"{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"frame_id":"camera_top","width":{},"height":{},"encoding":"yuyv","step":{},"data":""#,
                            msg.width,
                            msg.height,
                            msg.width * 2
                        )
                        .as_bytes(),
                    );
                    &msg.yuyv[..]
                }
            };
            let start = camera.len();
            camera.resize(start + base64::encoded_len(pixels.len(), true).unwrap_or(0), 0);
            let written = B64
                .encode_slice(pixels, &mut camera[start..])
                .map_err(|e| anyhow!("base64: {e}"))?;
            camera.truncate(start + written);
            camera.extend_from_slice(b"\"}");
            let written = self.write(Channel::Camera, time_ms, &camera);
            self.camera = camera;
            written?;
        }
        self.write(
            Channel::Input,
            time_ms,
            &serde_json::to_vec(&InputRecord::new(
                msg,
                time_ms,
                time_ms.saturating_add(self.wall_offset_ms.unwrap_or(0)),
            ))?,
        )?;
        let half = f64::from(msg.pose.theta) * 0.5;
        let pose = json!({
            "timestamp": stamp, "frame_id": "field",
            "pose": {"position": {"x": msg.pose.x, "y": msg.pose.y, "z": 0.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": half.sin(), "w": half.cos()}},
        });
        self.write(Channel::Pose, time_ms, &serde_json::to_vec(&pose)?)
    }

    /// The frame's pixels as JPEG in `self.jpeg`: the camera's own YCbCr 4:2:2,
    /// no conversion to RGB on the way.
    fn encode_jpeg(&mut self, msg: &FrameInputMsg) -> anyhow::Result<()> {
        let expected = msg.width as usize * msg.height as usize * 2;
        let (Ok(width), Ok(height)) = (u16::try_from(msg.width), u16::try_from(msg.height)) else {
            anyhow::bail!("a {}x{} frame is too large for JPEG", msg.width, msg.height);
        };
        if msg.yuyv.len() != expected || width % 2 != 0 {
            anyhow::bail!(
                "a {}x{} frame with {} bytes of YUYV (expected {expected}, an even width)",
                msg.width,
                msg.height,
                msg.yuyv.len()
            );
        }
        self.jpeg.clear();
        let mut encoder = jpeg_encoder::Encoder::new(&mut self.jpeg, self.options.jpeg_quality);
        encoder.set_sampling_factor(jpeg_encoder::SamplingFactor::R_4_2_2);
        encoder
            .encode_image(Yuyv {
                data: &msg.yuyv,
                width,
                height,
            })
            .map_err(|e| anyhow!("{}: JPEG: {e}", self.path.display()))
    }

    /// A frame's result; the model too when a snapshot is due.
    pub fn result(
        &mut self,
        result: &FrameResult,
        time_ms: u64,
        out: &FrameOutput,
        ra: &RoomAwareness,
    ) -> anyhow::Result<()> {
        let record = ResultRecord {
            time_ms,
            tick: result.tick,
            confidence_current: result.confidence_current,
            confidence_mirrored: result.confidence_mirrored,
            command: result.command,
            trained: result.trained,
            view_centre_deg: out.view_centre.to_degrees(),
            percepts: out.percepts,
            look_at: result.look_at,
        };
        self.write(Channel::Result, time_ms, &serde_json::to_vec(&record)?)?;
        if let Some(stamp) = self.annotate.take() {
            self.tiles(stamp, ra)?;
        }
        let now = time_ms as f64 * 1e-3;
        if now >= self.next_model_s || now + MODEL_EVERY_S < self.next_model_s {
            self.next_model_s = now + MODEL_EVERY_S;
            self.model(ra)?;
        }
        Ok(())
    }

    /// The tiles in view drawn on the frame's image (`foxglove.ImageAnnotations`):
    /// an outline per tile, green where the frame gave the tile a histogram,
    /// grey where it did not (too few pixels, occluded).
    fn tiles(&mut self, stamp: serde_json::Value, ra: &RoomAwareness) -> anyhow::Result<()> {
        let extractor = ra.extractor();
        let seen: std::collections::BTreeSet<_> = extractor.percepts().iter().map(|p| p.tile).collect();
        let points: Vec<serde_json::Value> = extractor
            .views()
            .iter()
            .map(|view| {
                let perceived = seen.contains(&view.id);
                let colour = if perceived {
                    json!({"r": 0.2, "g": 0.9, "b": 0.2, "a": 1.0})
                } else {
                    json!({"r": 0.7, "g": 0.7, "b": 0.7, "a": 0.6})
                };
                json!({
                    "timestamp": stamp,
                    "type": 2,
                    "points": view.polygon.points().iter().map(|p| json!({"x": p[0], "y": p[1]})).collect::<Vec<_>>(),
                    "outline_color": colour,
                    "outline_colors": [],
                    "fill_color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.0},
                    "thickness": if perceived { 2.0 } else { 1.0 },
                })
            })
            .collect();
        let annotations = json!({"circles": [], "points": points, "texts": []});
        self.write(Channel::Tiles, self.time_ms, &serde_json::to_vec(&annotations)?)
    }

    fn model(&mut self, ra: &RoomAwareness) -> anyhow::Result<()> {
        let record = ModelRecord {
            time_ms: self.time_ms,
            known_tiles: ra.model().known_tiles(),
            model: B64.encode(ra.model().to_bytes()),
        };
        self.write(Channel::Model, self.time_ms, &serde_json::to_vec(&record)?)
    }

    /// A message from the team server or the GameController, as received.
    pub fn team_message(&mut self, event: TeamEvent, payload: &[u8]) -> anyhow::Result<()> {
        let record = TeamRecord {
            time_ms: self.time_ms,
            event,
            data: B64.encode(payload),
        };
        self.write(Channel::Team, self.time_ms, &serde_json::to_vec(&record)?)
    }

    /// The final model, then the file's index; the path.
    pub fn finish(mut self, ra: &RoomAwareness) -> anyhow::Result<PathBuf> {
        self.model(ra)?;
        self.writer
            .finish()
            .map_err(|e| anyhow!("{}: {e}", self.path.display()))?;
        Ok(self.path)
    }
}
