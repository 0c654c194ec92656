//! Simulated team (filled by the simulator issue).
