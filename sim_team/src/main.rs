//! `sim_team`: the simulated SPL team: renders what a robot's top camera sees, runs
//! the paper's experiments side by side with this project's modes, and plays games.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use robot_agent::camera::{camera_pose, CameraParams, HeadAngles, Intrinsics, TorsoTilt};
use robot_agent::frames::RobotPose;
use robot_agent::yuyv::YuyvBuffer;
use sim_team::experiment::{
    run_agent_trial, run_team_trial, run_trial, run_trials, summarize, Method, Protocol, Summary, Test,
};
use sim_team::game::{play, play_team, GameSettings};
use sim_team::render::{Effects, Renderer};
use sim_team::scenario::{self, Scenario, ScenarioSettings, ScenarioSummary};
use sim_team::team::{Network, TeamOptions};
use sim_team::venue::Venue;
use sim_team::world::{Disturbances, WorldParams};

/// Simulated SPL field in a room.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

/// Which rows of active gaze `challenge` runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum GazeRows {
    Off,
    On,
    Both,
}

/// Disturbance presets.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum DisturbanceLevel {
    /// A still hall, clean images.
    None,
    /// Lighting drift, half the walking spectators, camera noise, 8 ms exposure.
    Competition,
}

impl DisturbanceLevel {
    fn get(self) -> Disturbances {
        match self {
            DisturbanceLevel::None => Disturbances::NONE,
            DisturbanceLevel::Competition => Disturbances::COMPETITION,
        }
    }
}

/// Options of the world shared by the experiments and the game.
#[derive(clap::Args, Debug)]
struct WorldArgs {
    /// Seed of everything random (the hall too, unless --venue is given).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// A venue file (TOML, see docs/how-it-works.md) instead of the procedural hall.
    #[arg(long)]
    venue: Option<PathBuf>,
    /// Rendered image size (the room awareness runs on it).
    #[arg(long, default_value_t = 320)]
    width: u32,
    #[arg(long, default_value_t = 240)]
    height: u32,
    /// Frames per second per robot (camera, localization, room awareness).
    #[arg(long, default_value_t = 10.0)]
    rate_hz: f64,
    /// Image disturbances.
    #[arg(long, value_enum, default_value_t = DisturbanceLevel::Competition)]
    disturbances: DisturbanceLevel,
}

impl WorldArgs {
    fn venue(&self) -> anyhow::Result<Venue> {
        match &self.venue {
            Some(path) => Ok(sim_team::venue_file::load(path)?),
            None => Ok(Venue::procedural(self.seed)),
        }
    }

    fn params(&self) -> anyhow::Result<WorldParams> {
        check_size(self.width, self.height)?;
        if !(self.rate_hz.is_finite() && (1.0..=100.0).contains(&self.rate_hz)) {
            anyhow::bail!("--rate-hz {} must lie in 1..=100", self.rate_hz);
        }
        Ok(WorldParams {
            width: self.width,
            height: self.height,
            rate_hz: self.rate_hz,
            disturbances: self.disturbances.get(),
            seed: self.seed,
            ..WorldParams::default()
        })
    }
}

/// `--pace`: a positive, finite factor.
/// `base` with the configuration files' layers over it.
fn layered(
    base: robot_agent::RoomAwarenessParams,
    files: &[PathBuf],
) -> anyhow::Result<robot_agent::RoomAwarenessParams> {
    if files.is_empty() {
        return Ok(base);
    }
    let mut texts = Vec::with_capacity(files.len());
    for path in files {
        let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        texts.push((text, path.display().to_string()));
    }
    let layers: Vec<(&str, &str)> = texts.iter().map(|(t, o)| (t.as_str(), o.as_str())).collect();
    Ok(robot_agent::RoomAwarenessParams::layered(&base, &layers)?)
}

fn check_pace(pace: Option<f64>) -> anyhow::Result<Option<f64>> {
    match pace {
        Some(p) if !(p.is_finite() && p > 0.0) => {
            anyhow::bail!("--pace {p} must be a positive factor (1: real time)")
        }
        _ => Ok(pace),
    }
}

fn check_size(width: u32, height: u32) -> anyhow::Result<()> {
    if width < 16 || height < 12 || width % 2 != 0 || width > 4096 || height > 4096 {
        anyhow::bail!("image size {width}x{height}: width must be even, 16..=4096 by 12..=4096");
    }
    Ok(())
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Plays a five-against-five game in the hall and reports, per robot, the time
    /// spent mirrored, flips, purges, orientation resets and wrong signals.
    ///
    /// A warm-up lets every robot learn the hall at its correct kick-off pose;
    /// at kick-off some field players are put down mirrored (a bad start); then
    /// robots walk on their own localization, fall (and get up with an unknown
    /// heading) and are penalised (and put back at a touchline).
    ///
    /// With `--mode team` (the default) every robot's room awareness runs in a
    /// robot agent and each team has a team server: the agents' and servers' own
    /// logic on an in-memory bus on the simulated clock (a run repeats bit for
    /// bit), or with `--zenoh` over Zenoh on an embedded router on a free
    /// loopback port, with throwaway credentials, nothing to install. `--mode
    /// solo` and `--mode paper` run every robot's agent alone. The world runs in
    /// lock-step with the agents; `--real-time` paces it to the wall clock
    /// (`--pace` to a multiple of it).
    ///
    /// Example: sim_team game --duration-s 180 --mode sl-only
    Game {
        /// Playing time, simulated seconds.
        #[arg(long, default_value_t = 120.0)]
        duration_s: f64,
        /// Warm-up before kick-off, simulated seconds.
        #[arg(long, default_value_t = 20.0)]
        warm_up_s: f64,
        /// What runs on every robot.
        #[arg(long, value_enum, default_value_t = Method::Team)]
        mode: Method,
        /// Pace the simulation to the wall clock (team mode): `--pace 1`.
        #[arg(long, conflicts_with = "pace")]
        real_time: bool,
        /// Pace the simulation to at most this many simulated seconds per wall
        /// second (team mode; 1: real time, as the agents run on robots).
        #[arg(long, value_name = "FACTOR", allow_hyphen_values = true)]
        pace: Option<f64>,
        /// Team mode: do not act as the GameController. By default the simulator
        /// sends the GameController's control data (game state, penalties) to
        /// every agent over loopback UDP and takes their status packets, as the
        /// real GameController does at a competition.
        #[arg(long)]
        no_gamecontroller: bool,
        /// Team mode: the team over Zenoh on an embedded router (the agents'
        /// and servers' nodes as on robots: sessions, signatures and access
        /// rules, the GameController over UDP). By default the same agent and
        /// server code runs on an in-memory bus on the simulated clock, and a
        /// run repeats bit for bit.
        #[arg(long)]
        zenoh: bool,
        /// Team mode over Zenoh: no credentials. By default the run issues throwaway team
        /// credentials (as `team_server init-team`), the router admits only their
        /// users, and every message is signed and checked; this leaves all of
        /// that out, to compare.
        #[arg(long, requires = "zenoh")]
        insecure: bool,
        /// Every robot agent records its run to an MCAP file in this folder
        /// (`team{t}_player{p}.mcap`; Foxglove opens them with
        /// deploy/foxglove-layout.json, `robot_agent replay` runs them again);
        /// what they keep: the --record-* flags, sizes in docs/recording.md.
        #[arg(long, value_name = "DIR")]
        record: Option<PathBuf>,
        #[command(flatten)]
        recording: robot_agent::record::RecordArgs,
        /// An official game (team mode): the team learns the venue with its
        /// server during the warm-up (set-up); from kick-off no server, the
        /// agents talk in team-message parts over UDP on loopback within the
        /// budget the simulated GameController announces and counts (1200 a
        /// game); the report adds `messages_sent` per team.
        #[arg(long = "match")]
        match_mode: bool,
        /// Field players of each team put down mirrored at kick-off.
        #[arg(long, default_value_t = 1)]
        mirrored_starts: usize,
        /// Falls per minute of a walking robot.
        #[arg(long, default_value_t = 0.5)]
        falls_per_minute: f64,
        /// Penalties per minute of a field player (30 s each).
        #[arg(long, default_value_t = 0.25)]
        penalties_per_minute: f64,
        /// Print the report as JSON on stdout.
        #[arg(long)]
        json: bool,
        /// Room-awareness configuration of the simulated robots' agents (TOML,
        /// repeat for layers, each over the one before: a venue's file, then a
        /// robot's), over the mode's own (this project's defaults, or
        /// `room_awareness/config/paper.toml` for `--mode paper`).
        #[arg(long, value_name = "FILE")]
        config: Vec<PathBuf>,
        #[command(flatten)]
        world: WorldArgs,
    },
    /// Runs the paper's experiments (its Table 1) with the modes side by side.
    ///
    /// Protocol: the robot first learns the hall elsewhere (60 s walking a loop
    /// through the middle of the field, correctly localised), then it is put down
    /// at the start position beside the field with its self-localization set to
    /// the mirrored pose, learning online on; sides switch after half the trials;
    /// 200 s limit. Test 1 (head-only): the robot moves only its head.
    /// Test 2 (walking): it walks from one penalty position to the other and back
    /// on its own localization. A pose is correct within 0.5 m and 30°.
    ///
    /// Example: sim_team paper --trials 20 --walking-trials 10 --json > table.json
    Paper {
        /// Trials of test 1 (the paper: 20).
        #[arg(long, default_value_t = 20)]
        trials: usize,
        /// Trials of test 2 (the paper: 10).
        #[arg(long, default_value_t = 10)]
        walking_trials: usize,
        /// Modes to run (repeat the option); all when not given.
        #[arg(long, value_enum)]
        mode: Vec<Method>,
        /// Tests to run (repeat the option); both when not given.
        #[arg(long, value_enum)]
        test: Vec<Test>,
        /// Print a machine-readable summary on stdout (the table goes to stderr).
        #[arg(long)]
        json: bool,
        /// Worker threads (trials run in parallel; results do not depend on it).
        #[arg(long, default_value_t = default_jobs())]
        jobs: usize,
        /// Team mode: the team over Zenoh on an embedded router (the agents'
        /// and servers' nodes as on robots: sessions, signatures and access
        /// rules, the GameController over UDP). By default the same agent and
        /// server code runs on an in-memory bus on the simulated clock, and a
        /// run repeats bit for bit.
        #[arg(long)]
        zenoh: bool,
        /// Room-awareness configuration of the simulated robots' agents (TOML,
        /// repeat for layers, each over the one before: a venue's file, then a
        /// robot's), over the mode's own (this project's defaults, or
        /// `room_awareness/config/paper.toml` for `--mode paper`).
        #[arg(long, value_name = "FILE")]
        config: Vec<PathBuf>,
        #[command(flatten)]
        world: WorldArgs,
    },
    /// Runs team scenarios: five robots with their room awareness in robot agents
    /// and a team server, in lock-step (on the in-memory bus, or over Zenoh with
    /// `--zenoh` or `--connect`), against five opponents.
    ///
    /// fallen: a field player is knocked down and gets up with an unknown heading;
    /// measured: time from getting up until its heading is within 15 deg of the
    /// truth (held 2 s). cold-start: a substitute with no model, put down
    /// mirrored, joins 10 s after kick-off; measured: time until its pose is
    /// correct (0.5 m, 30 deg, held 5 s). mirrored-teammate: one robot is mirrored
    /// from the start and learns; measured: time until its pose is correct for
    /// good (60 s of play), rejections of its contributions, wrong flips.
    ///
    /// Without --connect or --listen everything runs in this process (on the
    /// in-memory bus, or with --zenoh on an embedded router). With them the router, `team_server --team N` and
    /// `robot_agent run --team N --player P` (players 1 to 5) run elsewhere; the
    /// simulator waits for the agents' liveliness and drives them (with `--mode
    /// peer --listen ENDPOINT` the agents connect to the simulator directly, as to
    /// a robot's own software, and reach the server on their own).
    ///
    /// Example: sim_team scenario fallen --trials 20 --json > fallen.json
    Scenario {
        /// Scenarios to run (all when none is given).
        #[arg(value_enum)]
        names: Vec<Scenario>,
        /// Trials of each scenario.
        #[arg(long, default_value_t = 20)]
        trials: usize,
        /// Print a machine-readable summary on stdout (the table goes to stderr).
        #[arg(long)]
        json: bool,
        /// Worker threads (embedded trials run in parallel; results do not depend
        /// on it, but over Zenoh on the timing of the servers' publications).
        #[arg(long, default_value_t = default_jobs())]
        jobs: usize,
        /// Embedded: the team over Zenoh on an embedded router (the agents'
        /// and servers' nodes as on robots: sessions, signatures and access
        /// rules, the GameController over UDP). By default the same agent and
        /// server code runs on an in-memory bus on the simulated clock, and a
        /// run repeats bit for bit.
        #[arg(long)]
        zenoh: bool,
        /// An official game: the team learns the venue with its server during
        /// the warm-up; from kick-off no server, team-message parts over UDP on
        /// loopback within the budget the simulated GameController announces
        /// and counts; rows add `messages_sent` (mean per trial),
        /// `messages_sent_max` and `messages_over_budget`. In memory only.
        #[arg(long = "match")]
        match_mode: bool,
        /// Every robot's agent alone: no server and no team messages (the
        /// `solo` of `game --mode solo`), to compare. In memory only.
        #[arg(long, conflicts_with = "match_mode")]
        alone: bool,

        /// SPL team number of the simulated team (and of the external agents).
        #[arg(long, default_value_t = 1)]
        team: u8,
        /// With --connect: the team's credentials folder (`team_server
        /// init-team` output). The simulator is every robot's own software: it
        /// logs in as each robot (`DIR/robot<P>`) and seals that robot's frames
        /// with its key, so agents and server run with `--identity`.
        #[arg(long, value_name = "DIR")]
        team_credentials: Option<std::path::PathBuf>,
        /// With --connect: act as the GameController for the external agents
        /// too: control data to 127.0.0.1:<PORT + player>, their status
        /// packets taken on 127.0.0.1:PORT (start each agent with
        /// `--gamecontroller 127.0.0.1:<PORT + player> --gamecontroller-return-port PORT`).
        #[arg(long, value_name = "PORT")]
        gamecontroller_base_port: Option<u16>,
        /// Learning at the kick-off positions before play, simulated seconds.
        #[arg(long, default_value_t = 20.0)]
        warm_up_s: f64,
        /// Longest time measured after the event, simulated seconds.
        #[arg(long, default_value_t = 60.0)]
        limit_s: f64,
        /// Pace the simulation to at most this many simulated seconds per wall
        /// second (1: real time, as the agents run on robots). By default the
        /// world runs in lock-step as fast as the agents answer.
        #[arg(long, value_name = "FACTOR", allow_hyphen_values = true)]
        pace: Option<f64>,
        /// Room-awareness configuration of the simulated robots' agents (TOML,
        /// repeat for layers, each over the one before: a venue's file, then a
        /// robot's), over the mode's own (this project's defaults, or
        /// `room_awareness/config/paper.toml` for `--mode paper`).
        #[arg(long, value_name = "FILE")]
        config: Vec<PathBuf>,
        #[command(flatten)]
        world: WorldArgs,
        #[command(flatten)]
        network: protocol::net::NetworkArgs,
    },
    /// Runs the challenge: conditions like a real game (heads on the ball,
    /// learned in play, another day's lighting, another robot's camera, a
    /// crowded hall, near-symmetric halls), each a row per method, over many
    /// trials of a five-against-five game in which the robot under test meets
    /// a mirrored event (a fall turning it round, a lost pose, a substitute put
    /// down mirrored) at a random time. Rows: condition, likeness (near-symmetric),
    /// mode, trials, correct, median_s and p95_s (from the event to a correct
    /// pose, null when not reached), wrong_signals (flips of any robot of the
    /// team while its pose was right, whole trials), robot_hours, the share of
    /// head time away from the ball, 95 % confidence intervals of the share
    /// correct, the median, the p95 and the wrong signals per robot-hour (the
    /// `_ci` fields; null or `?`: not bounded by these trials, as 50 trials
    /// never bound a p95 from above), and every trial's outcome. The table
    /// goes to stderr with --json, the JSON array to stdout.
    ///
    /// A full run is many CPU-hours: `--shard I/N` runs the I-th of N disjoint
    /// parts of the same run (on N machines, a job array, GNU parallel), and
    /// `sim_team merge-results` combines their JSON into the table one run gives;
    /// `sim_team compare-results` compares two runs of the same trials.
    ///
    /// Example: sim_team challenge --condition heads-on-ball --mode solo --trials 50 --json > rows.json
    Challenge {
        /// Conditions to run (all when none is given; repeat or separate by commas).
        #[arg(long, value_enum, value_delimiter = ',')]
        condition: Vec<sim_team::challenge::Condition>,
        /// Methods to run (all when none is given).
        #[arg(long, value_enum, value_delimiter = ',')]
        mode: Vec<Method>,
        /// Trials of each row.
        #[arg(long, default_value_t = 50)]
        trials: usize,
        /// Near-symmetric halls: the likenesses of their two ends, 0 (unlike) to 1
        /// (the same), a row each.
        #[arg(long, value_delimiter = ',', default_value = "0,0.25,0.5,0.75,0.9,1")]
        likeness: Vec<f64>,
        /// Run only the I-th of N parts of the trials (1 <= I <= N): trial k is
        /// in part (k mod N) + 1. Every trial is seeded by its index, so the parts
        /// merge into the whole run (`sim_team merge-results`).
        #[arg(long, value_name = "I/N")]
        shard: Option<sim_team::challenge::Shard>,
        /// Active gaze (the paper's open issue): `on`, the robots' behaviour
        /// honours the glances their room awareness asks for between its looks
        /// at the ball; `off`, it ignores them; `both`, a row of each.
        #[arg(long, value_enum, default_value_t = GazeRows::Off)]
        gaze: GazeRows,
        /// Print the rows as JSON on stdout (the table goes to stderr).
        #[arg(long)]
        json: bool,
        /// Worker threads (results do not depend on it).
        #[arg(long, default_value_t = default_jobs())]
        jobs: usize,
        /// Seed of everything random; the halls are the procedural halls of
        /// seeds SEED to SEED + 9 in turn (unless --venue is given).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// A venue file (TOML) instead of the procedural halls, for every
        /// condition but near-symmetric (crowded adds its people, not
        /// neighbouring fields).
        #[arg(long)]
        venue: Option<PathBuf>,
        /// Frames per second per robot.
        #[arg(long, default_value_t = 10.0)]
        rate_hz: f64,
        /// Longest time measured after the event, simulated seconds.
        #[arg(long, default_value_t = 60.0)]
        limit_s: f64,
        /// After the pose has counted as correct (right for 3 s), go on
        /// playing this many simulated seconds and count the wrong signals
        /// then too, as a game goes on (0: the trial ends there). The rows
        /// say how many came after the correction and how many corrected
        /// trials ended wrong; runs with other values do not merge.
        #[arg(long, default_value_t = 0.0, value_name = "SECONDS")]
        watch_after_s: f64,
        /// Room-awareness configuration of the simulated robots (TOML, repeat
        /// for layers), over each mode's own.
        #[arg(long, value_name = "FILE")]
        config: Vec<PathBuf>,
        /// `solo` and `team`: tiles on the hall's walls as a team measures them
        /// at set-up (from the centre spot to the nearest wall along the field's
        /// axes; `[tiles] walls`, under --config), not on the paper's cylinder.
        /// A row's JSON does not say it: keep runs with and without apart.
        #[arg(long)]
        measured_walls: bool,
    },
    /// Combines the JSON of `sim_team challenge --shard I/N --json` runs (or
    /// of whole runs) into the table a single run gives: each row's trials
    /// together, refused when a planned trial is missing or a trial has two
    /// different outcomes.
    ///
    /// Example: sim_team merge-results part1.json part2.json > rows.json
    MergeResults {
        /// The JSON files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Compares two runs of the same challenge trials (the JSON of `sim_team
    /// challenge --json` or of `merge-results`, from two builds or two
    /// configurations, the same --seed and --trials), trial against trial.
    /// Every trial is seeded by its index, so both runs meet the same halls,
    /// games and events until their robots first decide differently. Per row:
    /// correct before → after, the trials corrected only by the second run
    /// (gained) or only by the first (lost), corrected sooner or later, with
    /// fewer or more wrong signals, and the exact two-sided sign test of each
    /// pair (the chance of a split at least that uneven if the change moved
    /// trials either way alike). Under each row every changed trial, with the
    /// `--shard` that runs it alone to trace it. Rows only one run has are
    /// named. Trials that differ in their event (another --seed) or are
    /// missing from one run (a shard) are refused. With
    /// --gaze-off-against-on, one `--gaze both` run given twice: the rows
    /// without the active gaze against those with it.
    ///
    /// Example: sim_team compare-results before.json after.json
    CompareResults {
        /// The first run's JSON (the baseline).
        before: PathBuf,
        /// The second run's JSON (the change).
        after: PathBuf,
        /// Print the comparison as JSON on stdout (the table goes to stderr).
        #[arg(long)]
        json: bool,
        /// Compare the first run's rows without active gaze with the second
        /// run's rows with it (give the JSON of one `--gaze both` run twice):
        /// what the glances change, trial against trial.
        #[arg(long)]
        gaze_off_against_on: bool,
    },
    /// Draws the pictures of docs/how-it-works.md, like the paper's figures, from simulated
    /// trials of its protocol: confidence histories with the commands marked
    /// (head-only with this project's defaults and as published, walking), the
    /// background model unrolled with a sector's histograms, the field from above
    /// with the particles, and a camera image with the projected tiles. PNG, and
    /// SVG for the charts.
    ///
    /// Example: sim_team figures --out docs/figures
    Figures {
        /// Folder for the pictures (created if missing).
        #[arg(long, default_value = "docs/figures")]
        out: PathBuf,
        #[command(flatten)]
        world: WorldArgs,
    },
    /// Renders one robot's top-camera image of the hall as a PNG.
    ///
    /// Example: sim_team render --x -3 --y -2 --heading-deg 30 --out view.png
    Render {
        /// Robot position on the field, metres.
        #[arg(long, default_value_t = -3.0, allow_hyphen_values = true)]
        x: f64,
        #[arg(long, default_value_t = -2.0, allow_hyphen_values = true)]
        y: f64,
        /// Robot heading, degrees counter-clockwise from +x.
        #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
        heading_deg: f64,
        /// Head yaw and pitch, degrees (pitch > 0 looks down).
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        yaw_deg: f64,
        #[arg(long, default_value_t = 5.0, allow_hyphen_values = true)]
        pitch_deg: f64,
        /// Seed of the procedural hall.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// A venue file (TOML) instead of the procedural hall.
        #[arg(long)]
        venue: Option<PathBuf>,
        #[arg(long, default_value_t = 640)]
        width: u32,
        #[arg(long, default_value_t = 480)]
        height: u32,
        /// Output PNG file.
        #[arg(long, default_value = "view.png")]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    // The embedded agents and servers say what goes wrong, not that they started.
    protocol::logging::init_tracing("warn");
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// A progress bar on stderr; hidden when stderr is not a terminal (a log, a
/// pipe, CI), so only the results reach files.
fn progress_bar(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{msg:<28} [{bar:30}] {pos}/{len}  {elapsed} elapsed, eta {eta}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

/// CPU seconds this process has used (all threads).
fn cpu_seconds() -> f64 {
    let t = rustix::time::clock_gettime(rustix::time::ClockId::ProcessCPUTime);
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn fmt_s(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_string(), |x| format!("{x:.1}"))
}

fn pct(k: usize, n: usize) -> String {
    if n == 0 {
        "-".to_string()
    } else {
        format!("{:.0}%", 100.0 * k as f64 / n as f64)
    }
}

/// The table: the paper's columns, then what the paper leaves out.
fn table(rows: &[Summary]) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{:<8} {:<10} {:>6} {:>5} {:>5} {:>5} {:>9} {:>7} {:>8} {:>6} {:>6} {:>7}\n",
        "mode",
        "test",
        "trials",
        "flip",
        "purge",
        "fail",
        "signal s",
        "correct",
        "median s",
        "p95 s",
        "wrong",
        "error m"
    ));
    for r in rows {
        s.push_str(&format!(
            "{:<8} {:<10} {:>6} {:>5} {:>5} {:>5} {:>9} {:>7} {:>8} {:>6} {:>6} {:>7}\n",
            r.mode.name(),
            r.test.name(),
            r.trials,
            pct(r.flip, r.trials),
            pct(r.purge, r.trials),
            pct(r.failed, r.trials),
            r.mean_signal_s
                .map_or_else(|| "-".to_string(), |x| format!("{x:.1}")),
            pct(r.correct, r.trials),
            fmt_s(r.median_s),
            fmt_s(r.p95_s),
            r.wrong_signals,
            r.mean_error_m
                .map_or_else(|| "-".to_string(), |x| format!("{x:.2}")),
        ));
    }
    s
}

/// The scenarios' table.
fn scenario_table(rows: &[ScenarioSummary]) -> String {
    let mut s = format!(
        "{:<18} {:>6} {:>7} {:>8} {:>6} {:>11} {:>8} {:>8}\n",
        "scenario", "trials", "correct", "median s", "p95 s", "wrong flips", "rejected", "replaced"
    );
    for r in rows {
        s.push_str(&format!(
            "{:<18} {:>6} {:>7} {:>8} {:>6} {:>11} {:>8} {:>8}\n",
            r.scenario.name(),
            r.trials,
            pct(r.correct, r.trials),
            fmt_s(r.median_s),
            fmt_s(r.p95_s),
            r.wrong_flips,
            r.rejected_contributions
                .map_or_else(|| "-".to_string(), |n| n.to_string()),
            r.models_replaced
        ));
    }
    s
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Cmd::Game {
            duration_s,
            warm_up_s,
            mode,
            real_time,
            pace,
            no_gamecontroller,
            zenoh,
            insecure,
            record,
            recording,
            match_mode,
            mirrored_starts,
            falls_per_minute,
            penalties_per_minute,
            json,
            config,
            world,
        } => {
            for (name, v, max) in [
                ("--duration-s", duration_s, 3600.0),
                ("--warm-up-s", warm_up_s, 600.0),
                ("--falls-per-minute", falls_per_minute, 60.0),
                ("--penalties-per-minute", penalties_per_minute, 60.0),
            ] {
                if !(v.is_finite() && (0.0..=max).contains(&v)) {
                    anyhow::bail!("{name} {v} must lie in 0..={max}");
                }
            }
            let pace = if real_time { Some(1.0) } else { check_pace(pace)? };
            if mirrored_starts > 4 {
                anyhow::bail!("--mirrored-starts {mirrored_starts}: a team has 4 field players");
            }
            let settings = GameSettings {
                warm_up_s,
                duration_s,
                awareness: mode.world_awareness()?,
                mirrored_starts,
                robots_per_team: 5,
                world: WorldParams {
                    falls_per_minute,
                    penalties_per_minute,
                    penalty_s: 30.0,
                    ..world.params()?
                },
            };
            let bar = progress_bar(duration_s.round() as u64, "game, simulated s");
            let started = std::time::Instant::now();
            let mut on_second = |t: f64| bar.set_position(t.round() as u64);
            if match_mode && (mode != Method::Team || zenoh || no_gamecontroller || record.is_some()) {
                anyhow::bail!(
                    "--match is a team game on the in-memory bus with the simulated GameController: \
                         --mode team, without --zenoh, --no-gamecontroller or --record (a match's \
                         recording would need the team's key to replay)"
                );
            }
            let (report, team) = if mode != Method::SlOnly {
                if let Some(dir) = &record {
                    anyhow::Context::with_context(std::fs::create_dir_all(dir), || {
                        format!("cannot create {}", dir.display())
                    })?;
                }
                let options = TeamOptions {
                    network: if zenoh {
                        Network::Embedded
                    } else {
                        Network::InMemory
                    },
                    params: layered(mode.awareness()?.unwrap_or_default(), &config)?,
                    // Paper and solo: every robot's agent alone.
                    servers: mode == Method::Team,
                    record: record.clone(),
                    record_options: recording.options(),
                    match_from_s: match_mode.then_some(warm_up_s),
                    gamecontroller: !no_gamecontroller,
                    insecure,
                    game_length_s: warm_up_s + duration_s,
                    ..TeamOptions::default()
                };
                let (report, team) = play_team(&settings, world.venue()?, &options, pace, &mut on_second)?;
                (report, Some(team))
            } else {
                if pace.is_some() {
                    anyhow::bail!("--real-time and --pace need a mode with robot agents (not sl-only)");
                }
                if record.is_some() {
                    anyhow::bail!("--record needs a mode with robot agents (not sl-only)");
                }
                (play(&settings, world.venue()?, &mut on_second), None)
            };
            bar.finish_and_clear();
            let wall = started.elapsed().as_secs_f64();
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
                return Ok(());
            }
            println!(
                "{} game, {:.0} s after a {:.0} s warm-up; score {}:{}",
                mode.name(),
                report.simulated_s,
                warm_up_s,
                report.score[0],
                report.score[1]
            );
            println!(
                "{:<5} {:<6} {:<9} {:>10} {:>5} {:>6} {:>6} {:>6} {:>5} {:>9} {:>7}",
                "team",
                "player",
                "start",
                "mirrored s",
                "flips",
                "purges",
                "resets",
                "wrong",
                "falls",
                "penalties",
                "error m"
            );
            for r in &report.robots {
                println!(
                    "{:<5} {:<6} {:<9} {:>10.1} {:>5} {:>6} {:>6} {:>6} {:>5} {:>9} {:>7.2}",
                    r.team,
                    r.player,
                    if r.started_mirrored { "mirrored" } else { "correct" },
                    r.stats.mirrored_s,
                    r.stats.flips,
                    r.stats.purges,
                    r.stats.resets,
                    r.stats.wrong_signals,
                    r.stats.falls,
                    r.stats.penalties,
                    r.final_error_m
                );
            }
            let mirrored: f64 = report.robots.iter().map(|r| r.stats.mirrored_s).sum();
            let wrong: u32 = report.robots.iter().map(|r| r.stats.wrong_signals).sum();
            if let Some(team) = &team {
                for (number, c) in &team.servers {
                    println!(
                        "team server {number}: {} messages, {} model contributions accepted, {} rejected as mirrored, {} merged models sent, {} dropped",
                        c.received,
                        c.contributions_accepted,
                        c.contributions_rejected_mirrored,
                        c.queries_answered,
                        c.dropped_invalid + c.dropped_version + c.dropped_foreign
                    );
                }
                if let Some(gc) = &team.gamecontroller {
                    let used: u64 = team.agents.values().map(|a| a.gamecontroller_packets).sum();
                    let ignored: u64 = team.agents.values().map(|a| a.gamecontroller_ignored).sum();
                    let returns: u64 = gc.returns.values().sum();
                    println!(
                        "GameController (simulated): {} control packets sent, {used} used and {ignored} ignored by the agents; {returns} status packets from {} robots, {} refused",
                        gc.packets_sent,
                        gc.returns.len(),
                        gc.returns_refused
                    );
                }
            }
            println!(
                "total: {mirrored:.1} robot-seconds mirrored, {wrong} wrong signals; {:.0} simulated s in {wall:.1} wall s",
                report.simulated_s + warm_up_s
            );
            Ok(())
        }
        Cmd::Paper {
            trials,
            walking_trials,
            mode,
            test,
            json,
            jobs,
            zenoh,
            config,
            world,
        } => {
            let modes = if mode.is_empty() {
                Method::ALL.to_vec()
            } else {
                mode
            };
            let tests = if test.is_empty() {
                vec![Test::HeadOnly, Test::Walking]
            } else {
                test
            };
            let venue = world.venue()?;
            let protocol = Protocol {
                world: world.params()?,
                ..Protocol::default()
            };
            let started = std::time::Instant::now();
            let mut rows = Vec::new();
            for &t in &tests {
                let n = match t {
                    Test::HeadOnly => trials,
                    Test::Walking => walking_trials,
                };
                if n == 0 {
                    continue;
                }
                for &m in &modes {
                    let awareness = m.awareness()?;
                    let options = TeamOptions {
                        network: if zenoh {
                            Network::Embedded
                        } else {
                            Network::InMemory
                        },
                        params: layered(awareness.clone().unwrap_or_default(), &config)?,
                        ..TeamOptions::default()
                    };
                    let bar = progress_bar(n as u64, &format!("{} {}, trials", m.name(), t.name()));
                    let on_done = |_: usize| bar.inc(1);
                    let trial = |i: usize| {
                        match m {
                            Method::Team => run_team_trial(t, &protocol, &venue, &options, i, n),
                            // The agent a robot runs, alone.
                            Method::Paper | Method::Solo => {
                                run_agent_trial(t, &protocol, &venue, &options, i, n)
                            }
                            Method::SlOnly => Ok(run_trial(t, None, &protocol, &venue, i, n)),
                        }
                    };
                    let outcomes = run_trials(n, jobs, &trial, &on_done)?;
                    bar.finish_and_clear();
                    rows.push(summarize(m, t, &outcomes));
                }
            }
            let simulated: f64 = rows.iter().map(|r| r.simulated_s).sum();
            let footer = format!(
                "{:.0} simulated s in {:.1} wall s; correct: within {} m and {:.0} deg at the end of the trial\n",
                simulated,
                started.elapsed().as_secs_f64(),
                protocol.correct_m,
                protocol.correct_rad.to_degrees()
            );
            if json {
                eprint!("{}{footer}", table(&rows));
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{}{footer}", table(&rows));
            }
            Ok(())
        }
        Cmd::Scenario {
            names,
            trials,
            json,
            jobs,
            zenoh,
            match_mode,
            alone,
            team,
            team_credentials,
            gamecontroller_base_port,
            warm_up_s,
            limit_s,
            pace,
            config,
            world,
            network,
        } => {
            for (name, v, min, max) in [
                ("--warm-up-s", warm_up_s, 1.0, 600.0),
                ("--limit-s", limit_s, 1.0, 3600.0),
            ] {
                if !(v.is_finite() && (min..=max).contains(&v)) {
                    anyhow::bail!("{name} {v} must lie in {min}..={max}");
                }
            }
            let names = if names.is_empty() {
                Scenario::ALL.to_vec()
            } else {
                names
            };
            let external = !network.connect.is_empty() || !network.listen.is_empty();
            if external && names.contains(&Scenario::ColdStart) {
                anyhow::bail!(
                    "cold-start cannot run with --connect: it starts its substitute's agent itself, \
                     with no model, 10 s into the game, and with --connect the agents are processes \
                     this simulator does not start; run it without --connect (the embedded team runs \
                     the same agent and server code)"
                );
            }
            if gamecontroller_base_port.is_some() && !external {
                anyhow::bail!(
                    "--gamecontroller-base-port is for --connect: embedded runs are their own GameController"
                );
            }
            if !(1..=254).contains(&team) {
                anyhow::bail!("--team {team} must lie in 1..=254");
            }
            if team_credentials.is_some() && !external {
                anyhow::bail!(
                    "--team-credentials is for --connect or --listen: embedded runs issue their own"
                );
            }
            let pace = check_pace(pace)?;
            if (match_mode || alone) && (external || zenoh) {
                anyhow::bail!(
                    "--match and --alone run on the in-memory bus: without --zenoh, --connect or --listen"
                );
            }
            let options = TeamOptions {
                match_from_s: match_mode.then_some(warm_up_s),
                servers: !alone,
                credentials: team_credentials,
                external_gamecontroller_base_port: gamecontroller_base_port,
                network: if external {
                    Network::External(network)
                } else if zenoh {
                    Network::Embedded
                } else {
                    Network::InMemory
                },
                team_numbers: [team, team.wrapping_add(1).max(1)],
                params: layered(robot_agent::RoomAwarenessParams::default(), &config)?,
                ..TeamOptions::default()
            };
            // External agents are the same processes for every trial: one at a time.
            let jobs = if external { 1 } else { jobs };
            let venue = world.venue()?;
            let settings = ScenarioSettings {
                warm_up_s,
                limit_s,
                pace,
                world: world.params()?,
                ..ScenarioSettings::default()
            };
            let started = std::time::Instant::now();
            let mut rows = Vec::new();
            for &name in &names {
                let bar = progress_bar(trials as u64, &format!("{}, trials", name.name()));
                let on_done = |_: usize| bar.inc(1);
                let trial = |i: usize| scenario::run(name, &settings, &venue, &options, i);
                let outcomes = run_trials(trials, jobs, &trial, &on_done)?;
                bar.finish_and_clear();
                rows.push(scenario::summarize(name, &outcomes));
            }
            let footer = format!(
                "{:.0} simulated s in {:.1} wall s\n",
                rows.iter().map(|r| r.simulated_s).sum::<f64>(),
                started.elapsed().as_secs_f64()
            );
            if json {
                eprint!("{}{footer}", scenario_table(&rows));
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{}{footer}", scenario_table(&rows));
            }
            Ok(())
        }
        Cmd::Challenge {
            condition,
            mode,
            trials,
            likeness,
            shard,
            gaze,
            json,
            jobs,
            seed,
            venue,
            rate_hz,
            limit_s,
            watch_after_s,
            config,
            measured_walls,
        } => {
            use sim_team::challenge::{self, ChallengeRow, ChallengeSettings, Condition, Shard};
            if !(1..=100_000).contains(&trials) {
                anyhow::bail!("--trials {trials} must lie in 1..=100000");
            }
            if let Some(l) = likeness.iter().find(|l| !(0.0..=1.0).contains(*l)) {
                anyhow::bail!("--likeness {l} must lie in 0..=1");
            }
            if !(limit_s.is_finite() && (1.0..=3600.0).contains(&limit_s)) {
                anyhow::bail!("--limit-s {limit_s} must lie in 1..=3600");
            }
            if !(watch_after_s.is_finite() && (0.0..=3600.0).contains(&watch_after_s)) {
                anyhow::bail!("--watch-after-s {watch_after_s} must lie in 0..=3600");
            }
            if !(rate_hz.is_finite() && (1.0..=100.0).contains(&rate_hz)) {
                anyhow::bail!("--rate-hz {rate_hz} must lie in 1..=100");
            }
            let conditions = if condition.is_empty() {
                Condition::ALL.to_vec()
            } else {
                condition
            };
            let modes = if mode.is_empty() {
                Method::ALL.to_vec()
            } else {
                mode
            };
            let venue = venue.map(|p| sim_team::venue_file::load(&p)).transpose()?;
            let mut layers = Vec::with_capacity(config.len());
            for path in &config {
                let text =
                    std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                layers.push((text, path.display().to_string()));
            }
            let settings = ChallengeSettings {
                hall_seed: seed,
                measured_walls,
                layers,
                limit_s,
                watch_after_s,
                world: WorldParams {
                    rate_hz,
                    seed,
                    ..ChallengeSettings::default().world
                },
                ..ChallengeSettings::default()
            };
            let shard = shard.unwrap_or(Shard::ALL);
            let indices = shard.trials(trials);
            let options = TeamOptions::default();
            let (wall, cpu) = (std::time::Instant::now(), cpu_seconds());
            let mut rows = Vec::new();
            for &c in &conditions {
                let likenesses: Vec<Option<f64>> = if c == Condition::NearSymmetric {
                    likeness.iter().map(|l| Some(*l)).collect()
                } else {
                    vec![None]
                };
                let gazes: &[bool] = match gaze {
                    GazeRows::Off => &[false],
                    GazeRows::On => &[true],
                    GazeRows::Both => &[false, true],
                };
                for &l in &likenesses {
                    for &m in &modes {
                        for &g in gazes {
                            let what = match l {
                                Some(l) => format!("{} {l} {}", c.name(), m.name()),
                                None => format!("{} {}", c.name(), m.name()),
                            };
                            let bar = progress_bar(indices.len() as u64, &what);
                            let on_done = |_: usize| bar.inc(1);
                            let settings = ChallengeSettings {
                                active_gaze: g,
                                ..settings.clone()
                            };
                            let trial = |k: usize| {
                                challenge::run_trial(c, l, m, &settings, venue.as_ref(), &options, indices[k])
                            };
                            let outcomes = run_trials(indices.len(), jobs, &trial, &on_done)?;
                            bar.finish_and_clear();
                            rows.push(ChallengeRow::new(c, l, (m, g), trials, outcomes));
                        }
                    }
                }
            }
            let cpu_s = cpu_seconds() - cpu;
            let done: usize = rows.iter().map(|r| r.trials).sum();
            let footer = format!(
                "{done} trials ({:.0} simulated s, {:.2} robot-hours) in {:.1} wall s, {cpu_s:.1} CPU s: {:.3} trials per CPU-second{}\n",
                rows.iter().flat_map(|r| &r.outcomes).map(|o| o.simulated_s).sum::<f64>(),
                rows.iter().map(|r| r.robot_hours).sum::<f64>(),
                wall.elapsed().as_secs_f64(),
                done as f64 / cpu_s.max(1e-9),
                if shard == Shard::ALL {
                    String::new()
                } else {
                    format!("; shard {}/{}", shard.index + 1, shard.count)
                }
            );
            if json {
                eprint!("{}{footer}", challenge::table(&rows));
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{}{footer}", challenge::table(&rows));
            }
            Ok(())
        }
        Cmd::MergeResults { files } => {
            let mut parts = Vec::with_capacity(files.len());
            for path in &files {
                parts.push(read_challenge_rows(path)?);
            }
            let rows = sim_team::challenge::merge(&parts)?;
            eprint!("{}", sim_team::challenge::table(&rows));
            println!("{}", serde_json::to_string_pretty(&rows)?);
            Ok(())
        }
        Cmd::CompareResults {
            before,
            after,
            json,
            gaze_off_against_on,
        } => {
            use sim_team::challenge::compare::Pairing;
            let pairing = if gaze_off_against_on {
                Pairing::GazeOffAgainstOn
            } else {
                Pairing::SameRows
            };
            let c = sim_team::challenge::compare::compare(
                &read_challenge_rows(&before)?,
                &read_challenge_rows(&after)?,
                pairing,
            )
            .map_err(|e| anyhow::anyhow!("{} against {}: {e}", before.display(), after.display()))?;
            let text = sim_team::challenge::compare::comparison_table(&c);
            if json {
                eprint!("{text}");
                println!("{}", serde_json::to_string_pretty(&c)?);
            } else {
                print!("{text}");
            }
            Ok(())
        }
        Cmd::Figures { out, world } => {
            let settings = sim_team::figures::FigureSettings {
                world: world.params()?,
                ..Default::default()
            };
            for path in sim_team::figures::write_figures(&out, &world.venue()?, &settings)? {
                println!("wrote {}", path.display());
            }
            Ok(())
        }
        Cmd::Render {
            x,
            y,
            heading_deg,
            yaw_deg,
            pitch_deg,
            seed,
            venue,
            width,
            height,
            out,
        } => {
            let venue = match venue {
                Some(path) => sim_team::venue_file::load(&path)?,
                None => Venue::procedural(seed),
            };
            check_size(width, height)?;
            let params = CameraParams::default();
            let mut renderer = Renderer::new(Intrinsics::from_params(&params).scaled_to(width, height));
            let pose = RobotPose::new(x, y, heading_deg.to_radians());
            let head = HeadAngles {
                yaw: yaw_deg.to_radians(),
                pitch: pitch_deg.to_radians(),
            };
            let cam = camera_pose(&pose, head, TorsoTilt::default(), &params);
            let mut img = YuyvBuffer::filled(width, height, [0, 128, 128])?;
            renderer.render(&venue, &cam, &[], &Effects::default(), &mut img);
            robot_agent::image_files::save_png(&out, width, height, img.to_rgb())?;
            println!("wrote {}", out.display());
            Ok(())
        }
    }
}

/// The rows in a JSON file of `sim_team challenge --json` (or of
/// `merge-results`); an error names the file.
fn read_challenge_rows(path: &std::path::Path) -> anyhow::Result<Vec<sim_team::challenge::ChallengeRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| {
        anyhow::anyhow!(
            "{}: not the JSON of `sim_team challenge --json`: {e}",
            path.display()
        )
    })
}
