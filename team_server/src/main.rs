//! `team_server`: the sideline machine's team service. Embeds a Zenoh router by
//! default (or joins an existing network with `--mode peer|client --connect`),
//! merges the robots' background models, fuses the team ball, cross-checks every
//! robot and keeps the merged model on disk. `team_server init-team` issues the
//! team's credentials.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Parser, Subcommand};
use protocol::net::{Mode, NetworkArgs};
use team_server::config::ServiceParams;
use team_server::init::{init_team, parse_players, InitTeam};
use team_server::node::{run, ServerConfig};

/// The sideline team service of the room awareness.
///
/// At a venue: `team_server init-team` once, copy each robot's folder to it,
/// then `team_server --team 5 --identity creds/server --listen tls/0.0.0.0:7447`.
/// Without --identity it serves loopback only (tcp/127.0.0.1:7447).
///
/// Example: team_server --team 5 --listen tcp/127.0.0.1:7447 --model venue.rawm
#[derive(Parser, Debug)]
#[command(version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Cmd>,
    /// SPL team number.
    #[arg(long, default_value_t = 1)]
    team: u8,
    /// The merged model file: loaded at start, written atomically every
    /// --snapshot-s seconds and at exit, with who it was learned from beside it
    /// (`<FILE>.contributors.toml`); a file without that, learned from keys the
    /// roster does not have, or from a robot later found mirrored, is not
    /// trusted (moved aside). Without it the model lives in memory only.
    #[arg(long, value_name = "FILE")]
    model: Option<PathBuf>,
    /// Seconds between writes of the model file (when it changed).
    #[arg(long, default_value_t = 10.0)]
    snapshot_s: f64,
    /// Seconds between publications of merged deltas, the team ball and verdicts.
    #[arg(long, default_value_t = 0.2)]
    publish_s: f64,
    /// Seconds between status lines in the log: robots present and flagged,
    /// messages received and dropped (invalid, other format version, other team,
    /// unauthenticated, stale, replayed, robot absent, queue full),
    /// contributions accepted and rejected, failed writes of the model file.
    #[arg(long, default_value_t = 10.0)]
    status_s: f64,
    /// How far a robot's wall clock may be from this machine's, seconds:
    /// messages beyond are dropped as stale (set the robots' clocks when
    /// deploying).
    #[arg(long, default_value_t = 10.0)]
    max_clock_skew_s: f64,
    /// Listen for the GameController's control data here (UDP, e.g.
    /// `0.0.0.0:3838`): while it is heard, robots it lists as substitutes do
    /// not vote (robots of the last game, test robots).
    #[arg(long, value_name = "ADDR")]
    gamecontroller: Option<std::net::SocketAddr>,
    /// Configuration file (TOML): `[tiles]` as the robots' files set it (the
    /// geometry the merged model is learned on; a contribution on another one
    /// is dropped, naming both), `[merge]` and `[crosscheck]`; unset fields keep
    /// their defaults, unknown fields are refused.
    #[arg(long, value_name = "FILE", env = "TEAM_SERVER_CONFIG")]
    config: Option<PathBuf>,
    #[command(flatten)]
    network: NetworkArgs,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Issues a team's credentials: an Ed25519 identity, a Zenoh user and a TLS
    /// certificate of the team's own authority for the server and every robot,
    /// and the roster of their public keys. Writes one folder per machine
    /// (`server/`, `robot<P>/`; copy each to its machine as it is) and
    /// `authority/` (keep it offline). Never overwrites a folder that is not
    /// empty.
    ///
    /// Example: team_server init-team --team 5 --players 1-7 --server-name 192.168.5.10 creds
    InitTeam {
        /// SPL team number.
        #[arg(long)]
        team: u8,
        /// Player numbers, e.g. `1-7` or `1-5,7`.
        #[arg(long, default_value = "1-7")]
        players: String,
        /// A name or address robots use to reach the server with TLS (repeat
        /// for more); localhost and 127.0.0.1 are always included.
        #[arg(long, value_name = "NAME")]
        server_name: Vec<String>,
        /// The folder to write (must not exist or be empty).
        dir: PathBuf,
    },
}

fn seconds(name: &str, v: f64) -> anyhow::Result<Duration> {
    if !(v.is_finite() && (0.01..=3600.0).contains(&v)) {
        anyhow::bail!("{name} {v} must lie in 0.01..=3600");
    }
    Ok(Duration::from_secs_f64(v))
}

fn main() -> ExitCode {
    protocol::logging::init_tracing(protocol::logging::NODE_DEFAULT);
    let cli = Cli::parse();
    if let Some(Cmd::InitTeam {
        team,
        players,
        server_name,
        dir,
    }) = cli.command
    {
        return match issue(team, &players, server_name, &dir) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::from(2)
            }
        };
    }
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

fn issue(team: u8, players: &str, mut names: Vec<String>, dir: &std::path::Path) -> anyhow::Result<()> {
    for n in ["localhost", "127.0.0.1"] {
        if !names.iter().any(|m| m == n) {
            names.push(n.to_string());
        }
    }
    let options = InitTeam {
        team,
        players: parse_players(players)?,
        server_names: names,
    };
    for folder in init_team(&options, dir)? {
        println!("wrote {}", folder.display());
    }
    println!(
        "copy each robot<P> folder to robot P (e.g. scp -r {0}/robot3 nao@robot3:room_awareness/identity), \
         server/ to the sideline machine; keep {0}/authority offline",
        dir.display()
    );
    Ok(())
}

async fn serve(cli: Cli) -> anyhow::Result<()> {
    if !(cli.max_clock_skew_s.is_finite() && (0.1..=86_400.0).contains(&cli.max_clock_skew_s)) {
        anyhow::bail!(
            "--max-clock-skew-s {} must lie in 0.1..=86400",
            cli.max_clock_skew_s
        );
    }
    let credentials = cli.network.credentials()?;
    let service = match &cli.config {
        Some(path) => ServiceParams::load(path)?,
        None => ServiceParams::default(),
    };
    let config = ServerConfig {
        team: cli.team,
        tiles: service.tiles,
        merge: service.merge,
        crosscheck: service.crosscheck,
        model_path: cli.model,
        publish_interval: seconds("--publish-s", cli.publish_s)?,
        snapshot_interval: seconds("--snapshot-s", cli.snapshot_s)?,
        status_interval: seconds("--status-s", cli.status_s)?,
        credentials,
        max_skew_ms: (cli.max_clock_skew_s * 1000.0) as u64,
        gamecontroller: cli.gamecontroller,
    };
    if config.credentials.is_none() {
        tracing::warn!(
            "no --identity: messages are neither signed nor checked (loopback or --insecure only)"
        );
    }
    let zenoh_config = cli.network.config(Mode::Router)?;
    // In client mode the router may not be up yet: keep trying (Ctrl-C stops).
    let Some(session) = protocol::net::open_patiently(zenoh_config, protocol::net::ctrl_c(), |e, wait| {
        tracing::warn!(error = %e, "no Zenoh session yet; trying again in {wait:?}");
    })
    .await
    else {
        return Ok(());
    };
    let counters = run(session.clone(), config, protocol::net::ctrl_c()).await?;
    println!("{counters:?}");
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing the session: {e}"))?;
    Ok(())
}
