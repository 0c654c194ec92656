//! `team_server`: the sideline machine's team service. Embeds a Zenoh router by
//! default (or joins an existing network with `--mode peer|client --connect`),
//! merges the robots' background models, fuses the team ball, cross-checks every
//! robot and keeps the merged model on disk.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use protocol::net::{Mode, NetworkArgs};
use team_server::node::{run, ServerConfig};

/// The sideline team service of the room awareness.
///
/// Example: team_server --team 5 --listen tcp/127.0.0.1:7447 --model venue.rawm
#[derive(Parser, Debug)]
#[command(version)]
struct Cli {
    /// SPL team number.
    #[arg(long, default_value_t = 1)]
    team: u8,
    /// The merged model file: loaded at start, written atomically every
    /// --snapshot-s seconds and at exit. Without it the model lives in memory only.
    #[arg(long, value_name = "FILE")]
    model: Option<PathBuf>,
    /// Seconds between writes of the model file (when it changed).
    #[arg(long, default_value_t = 10.0)]
    snapshot_s: f64,
    /// Seconds between publications of merged deltas, the team ball and verdicts.
    #[arg(long, default_value_t = 0.2)]
    publish_s: f64,
    /// Seconds between status lines in the log: robots present and flagged,
    /// messages received and dropped (invalid, other format version, other team),
    /// contributions accepted and rejected, failed writes of the model file.
    #[arg(long, default_value_t = 10.0)]
    status_s: f64,
    #[command(flatten)]
    network: NetworkArgs,
}

fn seconds(name: &str, v: f64) -> anyhow::Result<Duration> {
    if !(v.is_finite() && (0.01..=3600.0).contains(&v)) {
        anyhow::bail!("{name} {v} must lie in 0.01..=3600");
    }
    Ok(Duration::from_secs_f64(v))
}

fn main() -> ExitCode {
    robot_agent::logging::init_tracing(robot_agent::logging::NODE_DEFAULT);
    let cli = Cli::parse();
    let runtime = match tokio::runtime::Builder::new_multi_thread().enable_all().build() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: cannot start the runtime: {e}");
            return ExitCode::from(2);
        }
    };
    match runtime.block_on(serve(cli)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

async fn serve(cli: Cli) -> anyhow::Result<()> {
    let config = ServerConfig {
        team: cli.team,
        model_path: cli.model,
        publish_interval: seconds("--publish-s", cli.publish_s)?,
        snapshot_interval: seconds("--snapshot-s", cli.snapshot_s)?,
        status_interval: seconds("--status-s", cli.status_s)?,
        ..ServerConfig::default()
    };
    let zenoh_config = cli.network.config(Mode::Router)?;
    let session = protocol::net::open(zenoh_config).await?;
    let counters = run(session.clone(), config, protocol::net::ctrl_c()).await?;
    println!("{counters:?}");
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing the session: {e}"))?;
    Ok(())
}
