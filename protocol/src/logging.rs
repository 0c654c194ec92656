//! Logging set-up shared by the project's binaries.

/// What a node binary logs without `RUST_LOG`: its own news, Zenoh's warnings.
pub const NODE_DEFAULT: &str = "info,zenoh=warn";

/// Logs to standard error at the level `RUST_LOG` asks for (`default` without it);
/// colours only on a terminal, so a log file reads as plain text.
pub fn init_tracing(default: &str) {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| default.into()),
        )
        .with_writer(std::io::stderr)
        .init();
}
