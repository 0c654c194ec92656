//! Room awareness for NAO robots, after Bader, Prankl and Vincze, "Visual
//! Room-Awareness for Humanoid Robot Self-Localization" (OAGM 2013).
//!
//! The SPL field is point-symmetric, so a self-localization cannot tell a pose
//! from its mirror image. This library learns what lies beyond the field as colour
//! histograms on a cylinder of tiles, tracks the camera's viewing direction against
//! that model with a particle filter, and compares the confidence in the current
//! and in the mirrored pose. A behaviour controller turns those confidences into
//! *flip pose*, *purge reflection* and *reset orientation* commands for a
//! particle-filter self-localization.
//!
//! Every stage is a plain struct without I/O: `new(&Params)`, then `update` or a
//! stage-specific call per frame. [`pipeline::RoomAwareness`] wires them together:
//! hand it a [`FrameInput`] per camera frame (the YUYV image, the
//! self-localization's belief, head angles, torso tilt, odometry and the robot's
//! state) and apply the [`Command`] of its [`FrameOutput`]. No network, threads or
//! clocks: the caller owns the time. `robot_agent` runs it on a robot and in a
//! team; `room_awareness_capi` offers it to C and C++.

pub mod camera;
pub mod confidence;
pub mod controller;
pub mod filter;
pub mod frames;
pub mod gaze;
pub mod histogram;
pub mod matching;
pub mod model;
pub mod params;
pub mod photometric;
pub mod pipeline;
pub mod tiles;
pub mod yuyv;

pub use controller::{Command, FlipEvidence, FlipReason, RobotState, SelfLocalization};
pub use params::{ParamError, RoomAwarenessParams};
pub use pipeline::{FrameInput, FrameOutput, RoomAwareness};
