//! `robot_agent`: room awareness on a NAO.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use robot_agent::evaluate::{self, EvaluateOptions};
use robot_agent::RoomAwarenessParams;

/// Room awareness for NAO robots: tells a pose from its mirror image by the room
/// around the SPL field.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Cli {
    /// Configuration file (TOML); unset fields keep their defaults. Repeat it
    /// for layers, each over the one before, field by field: the venue's file,
    /// then the robot's (`--config venue.toml --config robot2.toml`; in the
    /// environment separated by commas).
    #[arg(long, global = true, env = "ROBOT_AGENT_CONFIG", value_delimiter = ',')]
    config: Vec<PathBuf>,
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Leave-one-out test on real images at known poses: learn the background from
    /// all images but one, then decide for that one between its true and its
    /// mirrored pose.
    ///
    /// Example: robot_agent evaluate-images ../shared/data/physar --pictures /tmp/physar
    EvaluateImages {
        /// Folder with one sub-folder per image (`<name>/imagetop.jpg`).
        dir: PathBuf,
        /// Poses file (TOML, `[[image]]` tables); default: the shipped poses of the
        /// physar data set.
        #[arg(long)]
        poses: Option<PathBuf>,
        /// How far a heading may be off, degrees; column shifts within it are
        /// searched for both poses alike.
        #[arg(long, default_value_t = 10.0)]
        heading_tolerance_deg: f64,
        /// Also write, for each image, `<DIR>/<name>.png`: the image with the
        /// tiles projected at its true pose, their perceived histograms and the
        /// leave-one-out model's (the paper's Fig. 4 b).
        #[arg(long, value_name = "DIR")]
        pictures: Option<PathBuf>,
    },
    /// Prints the effective configuration as TOML.
    ///
    /// Example: robot_agent --config my.toml print-config
    PrintConfig,
    /// Runs the agent of one robot on the team network: camera frames with the
    /// robot's state come in on `spl/team/{team}/robot/{player}/input` (from the
    /// robot's own software, or from `sim_team`), results, status, ball and model
    /// deltas go out, and the team server's merged model and verdicts come back.
    /// Keeps working alone when the server is unreachable. Stops on Ctrl-C.
    ///
    /// With --identity (the robot's folder from `team_server init-team`)
    /// everything it sends is signed and it takes only what the team's server
    /// signed; without, it talks on loopback only (see --insecure).
    ///
    /// Example: robot_agent run --team 5 --player 2 --identity ~/identity --connect tls/192.168.5.10:7447
    Run {
        /// SPL team number.
        #[arg(long, default_value_t = 1)]
        team: u8,
        /// Player number (1 to 20).
        #[arg(long, value_parser = clap::value_parser!(u8).range(1..=20))]
        player: u8,
        /// Seconds between status messages.
        #[arg(long, default_value_t = 0.2)]
        status_s: f64,
        /// Seconds between model deltas.
        #[arg(long, default_value_t = 1.0)]
        model_s: f64,
        /// Port the status packets go to on the GameController's host.
        #[arg(long, default_value_t = protocol::gamecontroller::RETURN_PORT)]
        gamecontroller_return_port: u16,
        /// A loopback endpoint (e.g. `tcp/127.0.0.1:7448`) where the robot's own
        /// software connects for its frames and results, on a session of their
        /// own: the frames stay on the robot and only the team's messages go over
        /// --connect. With --identity only a session with this robot's login may
        /// connect. Without it, frames and team share one session.
        #[arg(long, value_name = "ENDPOINT")]
        robot_listen: Option<String>,
        /// Seconds between status packets to the GameController (it requires
        /// 0.5 to 2).
        #[arg(long, default_value_t = 1.0)]
        gamecontroller_return_s: f64,
        /// Seconds without a GameController packet after which its last one no
        /// longer holds.
        #[arg(long, default_value_t = 4.0)]
        gamecontroller_timeout_s: f64,
        /// Listen for the GameController's control data here (UDP; on a robot
        /// `0.0.0.0:3838`): no learning while penalised or not playing, the team's
        /// model on return from a penalty; the status packet (pose, fallen,
        /// ball) back to the GameController's host, port 3939, every
        /// --gamecontroller-return-s. After --gamecontroller-timeout-s without a
        /// packet it goes by the robot software's own state again (and logs so).
        /// Without it, only the robot software's penalised flag counts.
        #[arg(long, value_name = "ADDR")]
        gamecontroller: Option<std::net::SocketAddr>,
        /// Record the run to this MCAP file (camera images, inputs, results,
        /// team and GameController messages, model snapshots; Foxglove opens
        /// it; `robot_agent replay` runs it again).
        #[arg(long, value_name = "FILE")]
        record: Option<PathBuf>,
        #[command(flatten)]
        recording: robot_agent::record::RecordArgs,
        /// An official game, where no sideline computer may talk to the robots:
        /// no team server; the agent hands its 32-byte part of the team message
        /// to the robot's software (`spl/team/T/robot/P/part/out` on the robot
        /// link) when it is worth sending, within its share of the GameController's
        /// message budget, and takes teammates' parts (`…/part/in`) for its own
        /// cross-check. Needs --identity (the team-message key) and
        /// --gamecontroller (the budget).
        #[arg(long = "match", requires_all = ["identity", "gamecontroller"])]
        match_mode: bool,
        /// Start with this venue model (the team server's model file from the
        /// set-up, `team_server --model FILE`): refused unless its provenance file
        /// beside it names this team and contributors the roster has, none found
        /// mirrored.
        #[arg(long, value_name = "FILE")]
        venue_model: Option<PathBuf>,
        /// How far the server's (and the frames' sender's) wall clock may be
        /// from this robot's, seconds: messages beyond are dropped as stale.
        #[arg(long, default_value_t = 10.0)]
        max_clock_skew_s: f64,
        #[command(flatten)]
        network: protocol::net::NetworkArgs,
    },
    /// Replays recordings (`run --record`, `sim_team game --record`) through the
    /// agent's logic, with the recorded parameters or those of `--config`, and
    /// compares each frame's result with the recorded one. Exit code 1 if a
    /// result differs while replaying raw pixels with the recorded parameters.
    /// A recording without an image for every frame (`--record-images none`,
    /// `--record-image-every N`) feeds the team's and the GameController's
    /// messages again and reports the recorded results.
    ///
    /// Example: robot_agent --config tuned.toml replay game/team1_player2.mcap
    Replay {
        /// MCAP files, one agent each.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Print a JSON summary per file instead of the table.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // A node says what it does; a replay or an evaluation only what goes wrong
    // (`RUST_LOG` overrides both).
    protocol::logging::init_tracing(match cli.command {
        Cmd::Run { .. } => protocol::logging::NODE_DEFAULT,
        _ => "warn",
    });
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn load_params(layers: &[PathBuf]) -> anyhow::Result<RoomAwarenessParams> {
    Ok(RoomAwarenessParams::load_layers(layers)?)
}

fn seconds(name: &str, v: f64) -> anyhow::Result<std::time::Duration> {
    if !(v.is_finite() && (0.01..=3600.0).contains(&v)) {
        anyhow::bail!("{name} {v} must lie in 0.01..=3600");
    }
    Ok(std::time::Duration::from_secs_f64(v))
}

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    let params = load_params(&cli.config)?;
    match cli.command {
        Cmd::Run {
            team,
            player,
            status_s,
            gamecontroller_return_s,
            gamecontroller_timeout_s,
            gamecontroller_return_port,
            robot_listen,
            model_s,
            gamecontroller,
            record,
            recording,
            match_mode,
            venue_model,
            max_clock_skew_s,
            network,
        } => {
            if !(max_clock_skew_s.is_finite() && (0.1..=86_400.0).contains(&max_clock_skew_s)) {
                anyhow::bail!("--max-clock-skew-s {max_clock_skew_s} must lie in 0.1..=86400");
            }
            let credentials = network.credentials()?;
            if credentials.is_none() {
                tracing::warn!(
                    "no --identity: messages are neither signed nor checked (loopback or --insecure only)"
                );
            }
            let config = robot_agent::node::AgentConfig {
                status_interval: seconds("--status-s", status_s)?,
                model_interval: seconds("--model-s", model_s)?,
                gamecontroller_return_interval: {
                    let [lo, hi] = protocol::gamecontroller::RETURN_INTERVAL_BOUNDS_S;
                    if !(lo..=hi).contains(&gamecontroller_return_s) {
                        anyhow::bail!(
                            "--gamecontroller-return-s {gamecontroller_return_s} must lie in {lo}..={hi} (the GameController's rule)"
                        );
                    }
                    seconds("--gamecontroller-return-s", gamecontroller_return_s)?
                },
                gamecontroller_timeout: seconds("--gamecontroller-timeout-s", gamecontroller_timeout_s)?,
                gamecontroller_return_port,
                gamecontroller,
                record,
                record_options: recording.options(),
                match_mode: match match_mode {
                    true => {
                        let dir = network
                            .identity
                            .as_ref()
                            .ok_or_else(|| anyhow::anyhow!("--match needs --identity"))?;
                        let key = protocol::auth::load_team_message_key(dir, team).map_err(|e| {
                            anyhow::anyhow!(
                                "--match needs the team-message key that `team_server init-team` writes \
                                 into every robot's folder (folders issued before it have none: issue \
                                 the team's credentials again): {e}"
                            )
                        })?;
                        let mut p = robot_agent::match_mode::MatchParams::new(key);
                        p.max_skew_ms = (max_clock_skew_s * 1000.0).min(f64::from(u32::MAX)) as u32;
                        Some(p)
                    }
                    false => None,
                },
                venue_model: match &venue_model {
                    Some(path) => Some(robot_agent::match_mode::load_venue_model(
                        path,
                        team,
                        credentials.as_ref().map(|c| &c.roster),
                        &params.tiles,
                    )?),
                    None => None,
                },
                credentials,
                max_skew_ms: (max_clock_skew_s * 1000.0) as u64,
                ..robot_agent::node::AgentConfig::new(team, player, params)
            };
            let zenoh_config = network.config(protocol::net::Mode::Peer)?;
            // The robot software's own session: listening on loopback only,
            // connected nowhere else.
            let robot_config = match &robot_listen {
                Some(endpoint) => {
                    if !protocol::net::is_loopback_endpoint(endpoint) {
                        anyhow::bail!(
                            "--robot-listen {endpoint}: the robot's own link must be a loopback endpoint"
                        );
                    }
                    let args = protocol::net::NetworkArgs {
                        mode: Some(protocol::net::Mode::Peer),
                        connect: Vec::new(),
                        listen: vec![endpoint.to_string()],
                        identity: network.identity.clone(),
                        insecure: false,
                        zenoh_config: None,
                        multicast_scouting: false,
                    };
                    Some(args.config(protocol::net::Mode::Peer)?)
                }
                None => None,
            };
            let runtime = tokio::runtime::Builder::new_multi_thread()
                .enable_all()
                .build()
                .context("cannot start the runtime")?;
            runtime.block_on(async move {
                // A robot boots before the sideline machine: without a router
                // yet, keep trying (Ctrl-C stops).
                let Some(session) =
                    protocol::net::open_patiently(zenoh_config, protocol::net::ctrl_c(), |e, wait| {
                        tracing::warn!(error = %e, "no Zenoh session yet; trying again in {wait:?}");
                    })
                    .await
                else {
                    return Ok(());
                };
                let robot = match robot_config {
                    Some(c) => Some(
                        zenoh::open(c)
                            .await
                            .map_err(|e| anyhow::anyhow!("the robot's own link: {e}"))?,
                    ),
                    None => None,
                };
                let counters = robot_agent::node::run_with_robot_link(
                    session.clone(),
                    robot.clone().unwrap_or_else(|| session.clone()),
                    config,
                    protocol::net::ctrl_c(),
                )
                .await?;
                if let Some(robot) = robot {
                    let _ = robot.close().await;
                }
                println!("{counters:?}");
                session
                    .close()
                    .await
                    .map_err(|e| anyhow::anyhow!("closing the session: {e}"))
            })?;
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Replay { files, json } => {
            // The recorded parameters unless a configuration file is given.
            let params = (!cli.config.is_empty()).then_some(params);
            let mut differs = false;
            if !json {
                println!(
                    "{:<40} {:>4} {:>6} {:>7} {:>9} {:>9} {:>10} {:>12}",
                    "file", "team", "player", "frames", "identical", "different", "commands", "flips"
                );
            }
            for file in &files {
                let r = robot_agent::record::replay(file, params.as_ref())?;
                // Only exact pixels must give the recorded results again.
                differs |= r.different > 0 && r.images == robot_agent::record::ImageFormat::Raw;
                if json {
                    println!("{}", serde_json::to_string(&r)?);
                    continue;
                }
                let replayed = |n: u64| if r.recomputed { n.to_string() } else { "-".into() };
                println!(
                    "{:<40} {:>4} {:>6} {:>7} {:>9} {:>9} {:>4} -> {:<4} {:>4} -> {:<4}",
                    file.display(),
                    r.team,
                    r.player,
                    r.recorded_frames,
                    replayed(r.identical),
                    replayed(r.different),
                    r.recorded_commands,
                    replayed(r.replayed_commands),
                    r.recorded_flips,
                    replayed(r.replayed_flips)
                );
                if !r.recomputed {
                    let kept = match (r.images, r.image_every) {
                        (robot_agent::record::ImageFormat::None, _) => "no images".to_string(),
                        (images, n) => format!("{} images of every {n}th frame only", images.name()),
                    };
                    println!(
                        "  results not recomputed: the recording keeps {kept}; {} team and GameController \
                         messages fed again ({} GameController packets used, {} ignored)",
                        r.team_events, r.gamecontroller_packets, r.gamecontroller_ignored
                    );
                } else if r.images == robot_agent::record::ImageFormat::Jpeg {
                    println!("  recomputed on JPEG pixels: results may differ from the recorded ones");
                }
                match r.final_model_identical {
                    Some(true) => println!("  the model learned again is the recorded one, byte for byte"),
                    Some(false) => println!("  the model learned again differs from the recorded one"),
                    None => {}
                }
                if let Some(tick) = r.first_different_tick {
                    println!("  first different result at tick {tick}");
                }
            }
            Ok(if differs && params.is_none() {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            })
        }
        Cmd::PrintConfig => {
            print!("{}", params.to_toml());
            Ok(ExitCode::SUCCESS)
        }
        Cmd::EvaluateImages {
            dir,
            poses,
            heading_tolerance_deg,
            pictures,
        } => {
            let poses = match poses {
                Some(p) => {
                    let text = std::fs::read_to_string(&p).with_context(|| format!("{}", p.display()))?;
                    evaluate::parse_poses(&text, &p.display().to_string())?
                }
                None => evaluate::parse_poses(evaluate::PHYSAR_POSES_TOML, "physar_poses.toml")?,
            };
            if !dir.is_dir() {
                anyhow::bail!(
                    "{}: not a folder (expected the physar data set, e.g. ../shared/data/physar)",
                    dir.display()
                );
            }
            let images = evaluate::load_posed_images(&dir, &poses)?;
            let options = EvaluateOptions {
                heading_tolerance_deg,
            };
            let verdicts = evaluate::evaluate(&params, &images, &options);
            println!(
                "{:<16} {:>5} {:>10} {:>10} {:>8} {:>6}  decision",
                "image", "tiles", "true", "mirrored", "margin", "shift"
            );
            for v in &verdicts {
                println!(
                    "{:<16} {:>5} {:>10.4} {:>10.4} {:>8.3} {:>6}  {}",
                    v.name,
                    v.tiles,
                    v.true_score,
                    v.mirrored_score,
                    v.margin,
                    v.shift,
                    if v.correct() { "true pose" } else { "MIRRORED" }
                );
            }
            if let Some(dir) = pictures {
                for path in evaluate::write_pictures(&params, &images, &verdicts, &dir)? {
                    println!("wrote {}", path.display());
                }
            }
            let correct = verdicts.iter().filter(|v| v.correct()).count();
            let smallest = verdicts.iter().map(|v| v.margin).fold(f64::INFINITY, f64::min);
            println!("smallest margin {smallest:.3}");
            println!("correct {correct}/{}", verdicts.len());
            Ok(if correct == verdicts.len() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
    }
}
