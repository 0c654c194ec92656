//! A simulated SPL field in a room: the field, the venue, a ray caster that renders
//! what a robot's top camera sees, symmetric field percepts and a Monte Carlo
//! self-localization, for driving `robot_agent` in tests and experiments.
//!
//! Status: field, venue, renderer, percepts and self-localization. Robot motion
//! with falls and penalties, the paper's experiments and the game are not built yet.

pub mod experiment;
pub mod field;
pub mod localization;
pub mod perception;
pub mod render;
pub mod venue;
