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
    /// User name to authenticate with (with --password-file); a team's robots
    /// and tools use `team<N>`, e.g. `team5`.
    #[arg(long, value_name = "NAME", requires = "password_file")]
    pub user: Option<String>,
    /// File whose first line is the password of --user (kept out of the command
    /// line, where every process could read it).
    #[arg(long, value_name = "FILE", requires = "user")]
    pub password_file: Option<PathBuf>,
    /// Routers: a file of `user:password` lines; a connection without one of
    /// them is refused.
    #[arg(long, value_name = "FILE")]
    pub credentials: Option<PathBuf>,
    /// Routers (with --credentials): each user `team<N>` may publish, subscribe,
    /// query and declare liveliness only under `spl/team/<N>/**`; everything else
    /// of a remote process is denied.
    #[arg(long, requires = "credentials")]
    pub isolate_teams: bool,
}

/// The team numbers of the `team<N>` users in a credentials file.
pub fn team_users(credentials: &str) -> Vec<u8> {
    let mut teams: Vec<u8> = credentials
        .lines()
        .filter_map(|l| l.split_once(':'))
        .filter_map(|(user, _)| user.trim().strip_prefix("team")?.parse().ok())
        .collect();
    teams.sort_unstable();
    teams.dedup();
    teams
}

/// The access control that keeps every team's user in its own key space.
pub fn team_isolation_acl(teams: &[u8]) -> String {
    let messages = "[\"put\", \"delete\", \"declare_subscriber\", \"query\", \"reply\", \"declare_queryable\", \"liveliness_token\", \"liveliness_query\", \"declare_liveliness_subscriber\"]";
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for t in teams {
        rules.push(format!(
            "{{ id: \"team{t}\", permission: \"allow\", flows: [\"ingress\", \"egress\"], messages: {messages}, key_exprs: [\"spl/team/{t}/**\"] }}"
        ));
        subjects.push(format!("{{ id: \"team{t}\", usernames: [\"team{t}\"] }}"));
        policies.push(format!("{{ rules: [\"team{t}\"], subjects: [\"team{t}\"] }}"));
    }
    format!(
        "{{ enabled: true, default_permission: \"deny\", rules: [{}], subjects: [{}], policies: [{}] }}",
        rules.join(", "),
        subjects.join(", "),
        policies.join(", ")
    )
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
            user: None,
            password_file: None,
            credentials: None,
            isolate_teams: false,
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
        if let (Some(user), Some(file)) = (&self.user, &self.password_file) {
            let text = std::fs::read_to_string(file)
                .map_err(|e| anyhow::anyhow!("password file {}: {e}", file.display()))?;
            let password = text.lines().next().unwrap_or("").trim_end();
            if password.is_empty() {
                anyhow::bail!("password file {}: the first line is empty", file.display());
            }
            set(&mut c, "transport/auth/usrpwd/user", format!("{user:?}"))?;
            set(&mut c, "transport/auth/usrpwd/password", format!("{password:?}"))?;
        }
        if let Some(file) = &self.credentials {
            let text = std::fs::read_to_string(file)
                .map_err(|e| anyhow::anyhow!("credentials file {}: {e}", file.display()))?;
            if !text.lines().any(|l| l.contains(':')) {
                anyhow::bail!("credentials file {}: no `user:password` line", file.display());
            }
            set(
                &mut c,
                "transport/auth/usrpwd/dictionary_file",
                format!("{:?}", file.display().to_string()),
            )?;
            if self.isolate_teams {
                let teams = team_users(&text);
                if teams.is_empty() {
                    anyhow::bail!(
                        "credentials file {}: --isolate-teams needs users named team<N>",
                        file.display()
                    );
                }
                set(&mut c, "access_control", team_isolation_acl(&teams))?;
            }
        }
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

/// A UDP port on 127.0.0.1 that was free a moment ago.
pub fn free_loopback_udp_port() -> std::io::Result<u16> {
    Ok(std::net::UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port())
}
