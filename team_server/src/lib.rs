//! The sideline team service: merges the background models the robots learn,
//! fuses a team ball, cross-checks each robot, and keeps the merged model (the
//! venue's model) on disk. [`merge`], [`crosscheck`] and [`playing`] are plain
//! structs without I/O; [`service`] is the server's logic on them, one call per
//! message, presence change, GameController packet, query or tick, handed its
//! clock; [`store`] writes the model file atomically; [`node`] wires the service
//! to Zenoh and UDP; [`init`] issues the team's credentials.

pub mod config;
/// The cross-check, shared with the robot agents (which run it themselves in
/// match mode): [`protocol::crosscheck`].
pub use protocol::crosscheck;
pub mod init;
pub mod merge;
pub mod node;
pub mod playing;
pub mod service;
pub mod store;
