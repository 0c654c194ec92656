//! A simulated SPL field in a room: the field, the venue, a ray caster that renders
//! what a robot's top camera sees, symmetric field percepts and a Monte Carlo
//! self-localization, for driving `robot_agent` in tests and experiments.
//!
//! Layers: [`field`] and [`venue`] (or [`venue_file`]) describe the world,
//! [`render`] draws it, [`perception`] and [`localization`] are the robot's
//! self-localization, [`world`] moves robots and ball on a simulated clock and
//! drives `robot_agent` on the rendered images, [`experiment`] runs the paper's
//! protocol and [`game`] plays a match.

pub mod bus;
pub mod challenge;
pub mod experiment;
pub mod field;
pub mod figures;
pub mod game;
pub mod gamecontroller;
pub mod localization;
pub mod perception;
pub mod render;
pub mod scenario;
pub mod team;
pub mod venue;
pub mod venue_file;
pub mod world;
