//! The sideline team service: merges the background models the robots learn,
//! fuses a team ball, cross-checks each robot, and keeps the merged model (the
//! venue's model) on disk. [`merge`] and [`crosscheck`] are plain structs without
//! I/O; [`store`] writes the model file atomically; [`node`] wires them to Zenoh;
//! [`init`] issues the team's credentials.

pub mod crosscheck;
pub mod init;
pub mod merge;
pub mod node;
pub mod playing;
pub mod store;
