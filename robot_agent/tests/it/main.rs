//! Integration tests of the room-awareness library (one test binary).

mod alloc_counter;
mod cli;
mod decoders;
mod pipeline;
mod properties;
mod real_data;
mod synthetic;
