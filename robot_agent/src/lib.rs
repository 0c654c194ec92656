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
//! stage-specific call per frame. [`pipeline::RoomAwareness`] wires them together;
//! [`node`] runs it on the team network (Zenoh), [`team`] converts models to and
//! from the team protocol.

pub mod agent;
pub mod camera;
pub mod confidence;
pub mod controller;
pub mod evaluate;
pub mod filter;
pub mod frames;
pub mod histogram;
pub mod image;
pub mod io;
pub mod logging;
pub mod matching;
pub mod model;
pub mod node;
pub mod params;
pub mod photometric;
pub mod pictures;
pub mod pipeline;
pub mod record;
pub mod team;
pub mod tiles;

pub use controller::{Command, RobotState, SelfLocalization};
pub use params::{ParamError, RoomAwarenessParams};
pub use pipeline::{FrameInput, FrameOutput, RoomAwareness};
