//! Recording a robot agent's run to MCAP, and replaying it.
//!
//! MCAP (<https://mcap.dev>) is the robotics log format Foxglove and other
//! tools open. A recording holds what one agent received and what it answered,
//! in the order it happened, so that [`replay`] can feed the same inputs
//! through the same logic ([`crate::agent::Agent`]) and compare. Every channel is
//! JSON with a JSON Schema stored in the file; chunks are zstd-compressed unless
//! [`RecordOptions`] say otherwise, which also set what is kept of the camera
//! (raw, JPEG, every n-th frame, nothing). The topics, for team `t` and player
//! `p` (see `docs/recording.md`):
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/room_awareness/config` | `room_awareness.Config` | team, player, parameters (TOML), intervals; first |
//! | `/spl/team/t/robot/p/camera` | `foxglove.RawImage` (`yuyv`) or `foxglove.CompressedImage` (`jpeg`) | the camera image, before its input; absent with `images = none` |
//! | `/spl/team/t/robot/p/input` | `room_awareness.FrameInput` | the frame's state: pose, spreads, head, flags, occluders, ball |
//! | `/spl/team/t/robot/p/pose` | `foxglove.PoseInFrame` | the believed pose (frame `field`) |
//! | `/spl/team/t/robot/p/result` | `room_awareness.FrameResult` | confidences, command, trained |
//! | `/spl/team/t/robot/p/team` | `room_awareness.TeamEvent` | a message from the team server or the GameController, as received |
//! | `/spl/team/t/robot/p/model` | `room_awareness.Model` | the background model, every 10 s of frame time and at the end |
//!
//! Log times are each frame's capture time on the robot's wall clock
//! ([`Recorder::set_wall_clock`]), in nanoseconds; a team event carries the
//! time of the latest frame; records keep their `time_ms` on the frames' clock.
//!
//! The parts: [`options`] (what is kept, how compressed), [`records`] (what each channel holds), [`schemas`] (their JSON
//! Schemas), [`writer`] ([`Recorder`]), [`reader`] (a bounded MCAP reader) and
//! [`replay`] (the recording through [`crate::agent::Agent::handle`] again).

pub mod options;
pub mod reader;
pub mod records;
pub mod replay;
pub mod schemas;
pub mod writer;

pub use options::{ChunkCompression, ImageFormat, RecordArgs, RecordOptions};
pub use reader::{for_each_message, MAX_RECORD_BYTES};
pub use records::{ConfigRecord, InputRecord, ModelRecord, ResultRecord, TeamEvent, TeamRecord};
pub use replay::{replay, replay_bytes, ReplayReport};
pub use schemas::schemas;
pub use writer::Recorder;

/// Base64 of binary payloads in the JSON channels.
const B64: base64::engine::GeneralPurpose = base64::engine::general_purpose::STANDARD;

#[cfg(test)]
mod tests;
