//! Integration tests of the simulator: the paper's protocol, games, the CLI.

mod challenge;
mod cli;
mod decoders;
mod experiments;
mod games;
mod team;
