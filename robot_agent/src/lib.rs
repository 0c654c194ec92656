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
//! The algorithm is the [`room_awareness`] crate (no I/O, no network), re-exported
//! here module by module; this crate adds the robot agent: [`agent`] (the logic
//! between the robot's software, the team and the GameController), [`match_mode`]
//! (the team without a server in an official game: team-message parts, the
//! cross-check among teammates, the message budget), [`node`] (it on the team
//! network, Zenoh), [`record`] (MCAP recording and replay), and the tools
//! ([`evaluate`], [`pictures`], [`image_files`]).

pub mod agent;
pub mod evaluate;
pub mod image_files;
pub mod match_mode;
pub mod node;
pub mod pictures;
pub mod record;

pub use room_awareness::{
    camera, confidence, controller, filter, frames, gaze, histogram, matching, model, params, photometric,
    pipeline, tiles, yuyv,
};
pub use room_awareness::{
    Command, FrameInput, FrameOutput, ParamError, RobotState, RoomAwareness, RoomAwarenessParams,
    SelfLocalization,
};
