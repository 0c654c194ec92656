//! The network options every binary shares (as Zenoh's examples do): one clap
//! struct, flattened into each binary, that builds the Zenoh configuration.

use std::path::PathBuf;

/// Zenoh's role for this process.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Routes for others (the team server embeds one by default).
    Router,
    /// Talks to peers directly and through routers.
    Peer,
    /// Talks through one router only; fails to start without it.
    Client,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::Router => "router",
            Mode::Peer => "peer",
            Mode::Client => "client",
        }
    }
}

/// How to reach the team network.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct NetworkArgs {
    /// Zenoh mode (router, peer or client); each binary has its own default.
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeat for more).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeat for more).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// A Zenoh configuration file (JSON5) to start from; the options above
    /// override it.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Find routers and peers by multicast scouting (off: only --connect).
    #[arg(long)]
    pub multicast_scouting: bool,
}

impl NetworkArgs {
    /// Loopback-only options for tests and the in-process demo.
    pub fn loopback(mode: Mode, listen: Option<String>, connect: Option<String>) -> Self {
        Self {
            mode: Some(mode),
            connect: connect.into_iter().collect(),
            listen: listen.into_iter().collect(),
            zenoh_config: None,
            multicast_scouting: false,
        }
    }

    /// The Zenoh configuration, with `default_mode` unless `--mode` says otherwise.
    pub fn config(&self, default_mode: Mode) -> anyhow::Result<zenoh::Config> {
        let mut c = match &self.zenoh_config {
            Some(path) => {
                zenoh::Config::from_file(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?
            }
            None => zenoh::Config::default(),
        };
        let set = |c: &mut zenoh::Config, key: &str, value: String| {
            c.insert_json5(key, &value)
                .map_err(|e| anyhow::anyhow!("zenoh config {key} = {value}: {e}"))
        };
        let mode = self.mode.unwrap_or(default_mode);
        set(&mut c, "mode", format!("\"{}\"", mode.name()))?;
        if !self.connect.is_empty() {
            set(&mut c, "connect/endpoints", json_list(&self.connect))?;
        }
        if !self.connect.is_empty() && mode != Mode::Client {
            // A peer or router waits up to a second for the endpoints, then starts
            // anyway and keeps
            // trying every second at most: a robot must work alone while the
            // sideline machine is down, and find it again when it is back.
            set(&mut c, "connect/exit_on_failure", "false".to_string())?;
            set(&mut c, "connect/timeout_ms", "1000".to_string())?;
            set(
                &mut c,
                "connect/retry",
                "{ period_init_ms: 250, period_max_ms: 1000, period_increase_factor: 2 }".to_string(),
            )?;
        }
        if !self.listen.is_empty() {
            set(&mut c, "listen/endpoints", json_list(&self.listen))?;
        }
        set(
            &mut c,
            "scouting/multicast/enabled",
            self.multicast_scouting.to_string(),
        )?;
        set(&mut c, "scouting/delay", "0".to_string())?;
        Ok(c)
    }
}

fn json_list(items: &[String]) -> String {
    let quoted: Vec<String> = items.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", quoted.join(","))
}

/// Opens a Zenoh session (with a message that says what failed).
pub async fn open(config: zenoh::Config) -> anyhow::Result<zenoh::Session> {
    zenoh::open(config)
        .await
        .map_err(|e| anyhow::anyhow!("cannot open the Zenoh session: {e}"))
}

/// Completes on Ctrl-C (SIGINT); never, where no handler can be installed.
pub async fn ctrl_c() {
    if tokio::signal::ctrl_c().await.is_err() {
        std::future::pending::<()>().await;
    }
}

/// A free TCP port on 127.0.0.1 (for tests and the in-process demo).
pub fn free_loopback_port() -> std::io::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}
