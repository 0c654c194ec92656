//! A simulated SPL field in a room: the field, the venue and a ray caster that
//! renders what a robot's top camera sees, for driving `robot_agent` in tests and
//! experiments.
//!
//! Status: field, venue and renderer. The self-localization, robot motion, the
//! paper's experiments and the game are not built yet.

pub mod field;
pub mod render;
pub mod venue;
