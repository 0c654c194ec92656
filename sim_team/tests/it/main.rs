//! Integration tests of the simulator: the paper's protocol, games, the CLI.

mod cli;
mod experiments;
mod games;
mod team;
