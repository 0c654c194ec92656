//! The network options every binary shares (as Zenoh's examples do): one clap
//! struct, flattened into each binary, that builds the Zenoh configuration.
//!
//! Secure by default: a process with no credentials folder (`--identity`)
//! listens and connects on loopback only, unless `--insecure` says otherwise.
//! With one, written by `team_server init-team`:
//! * messages are signed and checked end to end ([`crate::auth`]);
//! * the session logs in as the identity's own Zenoh user (`t5-robot3`), and a
//!   router (the server's folder) refuses every connection without a user of its
//!   dictionary and lets each robot's user publish only under its own
//!   `robot/{p}` keys and liveliness token, and hear and ask only the server
//!   ([`access_control`]);
//! * `tls/` endpoints use the team authority's certificates, both ways (mutual
//!   TLS), so nobody on the venue network reads or rewrites the traffic.
//!
//! Every session reassembles messages of at most [`MAX_ZENOH_MESSAGE_BYTES`]:
//! a larger one is dropped by Zenoh before it takes memory.

use std::path::{Path, PathBuf};

use crate::auth::{Credentials, Roster, SERVER};

/// Zenoh's role for this process.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Routes for others (the team server embeds one by default).
    Router,
    /// Talks to peers directly and through routers.
    Peer,
    /// Talks through one router only (and waits for it, retrying).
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

/// The largest message a session reassembles: the project's limit, a
/// signature and room for Zenoh's own headers (Zenoh's default is 1 GiB).
pub const MAX_ZENOH_MESSAGE_BYTES: usize = crate::MAX_MESSAGE_BYTES + 64 * 1024;

/// Where a router listens when not told: loopback only.
pub const DEFAULT_ROUTER_LISTEN: &str = "tcp/127.0.0.1:7447";

/// In a server's credentials folder: the Zenoh users its router admits
/// (`user:password` lines).
pub const USERS_FILE: &str = "zenoh_users.txt";
/// In a credentials folder: the team authority's certificate, this machine's
/// certificate and its private key (PEM), for `tls/` endpoints.
pub const CA_FILE: &str = "ca.pem";
pub const CERT_FILE: &str = "cert.pem";
pub const KEY_FILE: &str = "key.pem";

/// The Zenoh user name of a team's speaker: `t5-server`, `t5-robot3`.
pub fn zenoh_user(team: u8, speaker: u8) -> String {
    if speaker == SERVER {
        format!("t{team}-server")
    } else {
        format!("t{team}-robot{speaker}")
    }
}

/// How to reach the team network.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct NetworkArgs {
    /// Zenoh mode (router, peer or client); each binary has its own default.
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Endpoint to connect to, e.g. tls/192.168.1.10:7447 (repeat for more).
    /// Without --identity only loopback endpoints are allowed (see --insecure).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoint to listen on, e.g. tls/0.0.0.0:7447 (repeat for more). A router
    /// listens on tcp/127.0.0.1:7447 when not told; peers and clients listen
    /// nowhere when not told.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// This machine's credentials folder, written by `team_server init-team`
    /// (identity.toml, team.toml, TLS certificates; on the server also the Zenoh
    /// users): messages are signed and checked, the Zenoh session logs in as
    /// this identity, a router admits only the team's identities.
    #[arg(long, value_name = "DIR", env = "ROOM_AWARENESS_IDENTITY")]
    pub identity: Option<PathBuf>,
    /// Without --identity, allow endpoints that are not loopback: anyone on the
    /// network can then read and write the team's messages. For a lab network
    /// only, never at a venue.
    #[arg(long, conflicts_with = "identity")]
    pub insecure: bool,
    /// A Zenoh configuration file (JSON5) to start from; the options above
    /// override it.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Find routers and peers by multicast scouting (off: only --connect).
    /// Needs --identity or --insecure: it reaches beyond loopback.
    #[arg(long)]
    pub multicast_scouting: bool,
}

/// How a session logs in: a Zenoh user and, for `tls/` endpoints, the folder
/// with the team authority's certificate and this machine's.
#[derive(Clone, Debug)]
pub struct Login {
    pub user: String,
    pub password: String,
    pub tls_dir: Option<PathBuf>,
}

impl Login {
    /// The login of a machine's credentials (none if its identity has no
    /// Zenoh user and it came from no folder).
    pub fn of(credentials: &Credentials) -> Option<Self> {
        let (user, password) = credentials.identity.zenoh_user()?;
        Some(Self {
            user: user.to_string(),
            password: password.to_string(),
            tls_dir: credentials.dir.clone(),
        })
    }
}

/// What a router admits: users from a dictionary file, each team's robots and
/// server as the rosters say, and extra subjects (the simulator's world).
#[derive(Clone, Debug)]
pub struct RouterAccess {
    /// `user:password` lines.
    pub users_file: PathBuf,
    pub rosters: Vec<Roster>,
    /// A user that publishes every robot's camera frames and hears their
    /// results (the simulator's world, which is every robot's own software).
    pub world_user: Option<String>,
}

/// Whether an endpoint (`tcp/127.0.0.1:7447`, `tls/[::1]:7447`,
/// `tcp/localhost:7447`) is on loopback; anything else is not.
pub fn is_loopback_endpoint(endpoint: &str) -> bool {
    let address = endpoint.split_once('/').map_or(endpoint, |(_, a)| a);
    let address = address.split(['#', '?']).next().unwrap_or(address);
    let host = match address.rsplit_once(':') {
        Some((host, port)) if port.parse::<u16>().is_ok() => host,
        _ => address,
    };
    let host = host.trim_start_matches('[').trim_end_matches(']');
    host.eq_ignore_ascii_case("localhost")
        || host.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// Every string in a JSON value (the endpoints of a configuration file).
fn strings(value: &serde_json::Value, out: &mut Vec<String>) {
    match value {
        serde_json::Value::String(s) => out.push(s.clone()),
        serde_json::Value::Array(a) => a.iter().for_each(|v| strings(v, out)),
        serde_json::Value::Object(o) => o.values().for_each(|v| strings(v, out)),
        _ => {}
    }
}

/// The rules that let each robot publish only under its own keys and token
/// and hear and ask only its team's server; the server's and other users'
/// messages from the network are refused. The router's own session (the
/// embedded team server) is not subject to them.
pub fn access_control(rosters: &[Roster], world_user: Option<&str>) -> String {
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let list = |v: &[&str]| {
        let q: Vec<String> = v.iter().map(|s| format!("{s:?}")).collect();
        format!("[{}]", q.join(", "))
    };
    let all_kinds = list(&[
        "put",
        "delete",
        "declare_subscriber",
        "query",
        "reply",
        "declare_queryable",
        "liveliness_token",
        "liveliness_query",
        "declare_liveliness_subscriber",
    ]);
    // What a robot hears from the router, and what it may ask of it.
    let hear = list(&["put", "reply", "liveliness_token"]);
    let ask = list(&[
        "declare_subscriber",
        "query",
        "declare_liveliness_subscriber",
        "liveliness_query",
    ]);
    for roster in rosters {
        let t = roster.team();
        let team_keys = format!("[\"spl/team/{t}/server/**\", \"spl/team/{t}/alive/*\"]");
        rules.push(format!(
            "{{ id: \"t{t}-hear\", permission: \"allow\", flows: [\"egress\"], messages: {hear}, key_exprs: {team_keys} }}"
        ));
        rules.push(format!(
            "{{ id: \"t{t}-ask\", permission: \"allow\", flows: [\"ingress\"], messages: {ask}, key_exprs: {team_keys} }}"
        ));
        for p in roster.players() {
            let user = zenoh_user(t, p);
            rules.push(format!(
                "{{ id: \"{user}-own\", permission: \"allow\", flows: [\"ingress\", \"egress\"], messages: {all_kinds}, key_exprs: [\"spl/team/{t}/robot/{p}/**\", \"spl/team/{t}/alive/{p}\"] }}"
            ));
            subjects.push(format!("{{ id: \"{user}\", usernames: [\"{user}\"] }}"));
            policies.push(format!(
                "{{ rules: [\"{user}-own\", \"t{t}-hear\", \"t{t}-ask\"], subjects: [\"{user}\"] }}"
            ));
        }
    }
    if let Some(world) = world_user {
        rules.push(format!(
            "{{ id: \"world-frames\", permission: \"allow\", flows: [\"ingress\", \"egress\"], messages: {all_kinds}, key_exprs: [\"spl/team/*/robot/*/input\", \"spl/team/*/robot/*/output\", \"spl/team/*/alive/*\"] }}"
        ));
        subjects.push(format!("{{ id: \"{world}\", usernames: [\"{world}\"] }}"));
        policies.push(format!(
            "{{ rules: [\"world-frames\"], subjects: [\"{world}\"] }}"
        ));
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
            ..Self::default()
        }
    }

    /// The same options with a credentials folder.
    pub fn with_identity(mut self, dir: &Path) -> Self {
        self.identity = Some(dir.to_path_buf());
        self
    }

    /// The credentials of `--identity`, if given (read and checked).
    pub fn credentials(&self) -> anyhow::Result<Option<Credentials>> {
        match &self.identity {
            Some(dir) => Ok(Some(Credentials::load(dir)?)),
            None => Ok(None),
        }
    }

    /// The Zenoh configuration, with `default_mode` unless `--mode` says
    /// otherwise. A router whose identity is its team's server admits that
    /// team's identities only.
    pub fn config(&self, default_mode: Mode) -> anyhow::Result<zenoh::Config> {
        let credentials = self.credentials()?;
        let mode = self.mode.unwrap_or(default_mode);
        let access = match (&credentials, &self.identity) {
            (Some(c), Some(dir)) if mode == Mode::Router && c.identity.speaker() == SERVER => {
                let users_file = dir.join(USERS_FILE);
                if !users_file.exists() {
                    anyhow::bail!(
                        "{}: no {USERS_FILE}: a router needs the server's folder of `team_server init-team`",
                        dir.display()
                    );
                }
                Some(RouterAccess {
                    users_file,
                    rosters: vec![c.roster.clone()],
                    world_user: None,
                })
            }
            _ => None,
        };
        if let (Some(c), None) = (&credentials, credentials.as_ref().and_then(Login::of)) {
            anyhow::bail!(
                "{}: the identity has no Zenoh user (write the folder with `team_server init-team`)",
                c.dir.as_deref().unwrap_or(Path::new("?")).display()
            );
        }
        let login = credentials.as_ref().and_then(Login::of);
        self.config_with(default_mode, login.as_ref(), access.as_ref())
    }

    /// The Zenoh configuration with this login (user, TLS files) and, for a
    /// router, what it admits.
    pub fn config_with(
        &self,
        default_mode: Mode,
        login: Option<&Login>,
        access: Option<&RouterAccess>,
    ) -> anyhow::Result<zenoh::Config> {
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
        if !self.connect.is_empty() {
            // Wait up to a second for the endpoints, then start anyway and keep
            // trying, backing off to every 4 s, forever: a robot boots before
            // the sideline machine and must work alone until it is there, and
            // find it again after it restarted.
            set(&mut c, "connect/exit_on_failure", "false".to_string())?;
            set(&mut c, "connect/timeout_ms", "1000".to_string())?;
            set(
                &mut c,
                "connect/retry",
                "{ period_init_ms: 250, period_max_ms: 4000, period_increase_factor: 2 }".to_string(),
            )?;
        }
        if !self.listen.is_empty() {
            set(&mut c, "listen/endpoints", json_list(&self.listen))?;
        } else if self.zenoh_config.is_none() {
            // Only where told: Zenoh's defaults listen on every interface.
            let default = if mode == Mode::Router {
                json_list(&[DEFAULT_ROUTER_LISTEN.to_string()])
            } else {
                "[]".to_string()
            };
            set(&mut c, "listen/endpoints", default)?;
        }
        set(
            &mut c,
            "scouting/multicast/enabled",
            self.multicast_scouting.to_string(),
        )?;
        set(&mut c, "scouting/delay", "0".to_string())?;
        set(
            &mut c,
            "transport/link/rx/max_message_size",
            MAX_ZENOH_MESSAGE_BYTES.to_string(),
        )?;
        if login.is_none() && !self.insecure {
            let mut endpoints = Vec::new();
            for key in ["listen/endpoints", "connect/endpoints"] {
                if let Ok(json) = c.get_json(key) {
                    if let Ok(value) = serde_json::from_str::<serde_json::Value>(&json) {
                        strings(&value, &mut endpoints);
                    }
                }
            }
            if let Some(open) = endpoints.iter().find(|e| !is_loopback_endpoint(e)) {
                anyhow::bail!(
                    "{open} is not a loopback address and there are no credentials: give --identity DIR \
                     (written by `team_server init-team`), or --insecure to let anyone on that network \
                     read and write the team's messages"
                );
            }
            if self.multicast_scouting {
                anyhow::bail!(
                    "--multicast-scouting reaches beyond loopback: give --identity DIR, or --insecure"
                );
            }
        }
        if let Some(login) = login {
            set(&mut c, "transport/auth/usrpwd/user", format!("{:?}", login.user))?;
            set(
                &mut c,
                "transport/auth/usrpwd/password",
                format!("{:?}", login.password),
            )?;
            if let Some(dir) = &login.tls_dir {
                let (ca, cert, key) = (dir.join(CA_FILE), dir.join(CERT_FILE), dir.join(KEY_FILE));
                if ca.exists() && cert.exists() && key.exists() {
                    let path = |p: &Path| format!("{:?}", p.display().to_string());
                    set(&mut c, "transport/link/tls/root_ca_certificate", path(&ca))?;
                    set(&mut c, "transport/link/tls/listen_certificate", path(&cert))?;
                    set(&mut c, "transport/link/tls/listen_private_key", path(&key))?;
                    set(&mut c, "transport/link/tls/connect_certificate", path(&cert))?;
                    set(&mut c, "transport/link/tls/connect_private_key", path(&key))?;
                    set(&mut c, "transport/link/tls/enable_mtls", "true".to_string())?;
                } else if self
                    .listen
                    .iter()
                    .chain(&self.connect)
                    .any(|e| e.starts_with("tls/"))
                {
                    anyhow::bail!(
                        "{}: a tls/ endpoint needs {CA_FILE}, {CERT_FILE} and {KEY_FILE} there (`team_server init-team` writes them)",
                        dir.display()
                    );
                }
            }
        }
        // A robot's agent listening for its own software on the robot: only a
        // session with this machine's own login may connect (Zenoh refuses
        // incoming links of a node with a login but no dictionary).
        if let (Some(login), None, false) = (login, access, self.listen.is_empty()) {
            let dictionary = local_users_file(login)?;
            set(
                &mut c,
                "transport/auth/usrpwd/dictionary_file",
                format!("{:?}", dictionary.display().to_string()),
            )?;
        }
        if let Some(access) = access {
            if !access.users_file.exists() {
                anyhow::bail!("{}: no such users file", access.users_file.display());
            }
            set(
                &mut c,
                "transport/auth/usrpwd/dictionary_file",
                format!("{:?}", access.users_file.display().to_string()),
            )?;
            set(
                &mut c,
                "access_control",
                access_control(&access.rosters, access.world_user.as_deref()),
            )?;
        }
        Ok(c)
    }
}

/// A Zenoh dictionary that admits this login alone, written beside its TLS
/// files (or in the temporary folder), readable by its owner only.
fn local_users_file(login: &Login) -> anyhow::Result<PathBuf> {
    let dir = login.tls_dir.clone().unwrap_or_else(std::env::temp_dir);
    let path = dir.join(format!("local_users_{}.txt", login.user));
    let line = format!("{}:{}\n", login.user, login.password);
    if std::fs::read_to_string(&path).ok().as_deref() != Some(line.as_str()) {
        let mut options = std::fs::OpenOptions::new();
        options.write(true).create(true).truncate(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            options.mode(0o600);
        }
        let mut file = options
            .open(&path)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        std::io::Write::write_all(&mut file, line.as_bytes())
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    Ok(path)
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

/// Opens a Zenoh session, and where that fails (a client whose router is not
/// up yet: robots boot before the sideline machine) tries again, backing off
/// from 250 ms to every 4 s, until it opens or `shutdown` completes (`None`).
/// `on_retry` hears each failure with the wait before the next try.
pub async fn open_patiently(
    config: zenoh::Config,
    shutdown: impl std::future::Future<Output = ()>,
    mut on_retry: impl FnMut(&anyhow::Error, std::time::Duration),
) -> Option<zenoh::Session> {
    tokio::pin!(shutdown);
    let mut wait = std::time::Duration::from_millis(250);
    loop {
        let attempt = tokio::select! {
            _ = &mut shutdown => return None,
            opened = open(config.clone()) => opened,
        };
        match attempt {
            Ok(session) => return Some(session),
            Err(e) => on_retry(&e, wait),
        }
        tokio::select! {
            _ = &mut shutdown => return None,
            _ = tokio::time::sleep(wait) => {}
        }
        wait = (wait * 2).min(std::time::Duration::from_secs(4));
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(flavor = "multi_thread")]
    async fn a_client_started_before_its_router_connects_when_the_router_comes() {
        let port = free_loopback_port().unwrap();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let client = NetworkArgs::loopback(Mode::Client, None, Some(endpoint.clone()))
            .config(Mode::Client)
            .unwrap();
        let failures = std::sync::Arc::new(std::sync::atomic::AtomicU32::new(0));
        let counted = failures.clone();
        let waiting = tokio::spawn(open_patiently(client, std::future::pending(), move |_, _| {
            counted.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }));
        // No router for a while: the client keeps trying.
        while failures.load(std::sync::atomic::Ordering::Relaxed) < 2 {
            tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        }
        assert!(!waiting.is_finished());
        let router = open(
            NetworkArgs::loopback(Mode::Router, Some(endpoint), None)
                .config(Mode::Router)
                .unwrap(),
        )
        .await
        .unwrap();
        let session = tokio::time::timeout(std::time::Duration::from_secs(30), waiting)
            .await
            .expect("connects once the router is up")
            .unwrap()
            .expect("a session");
        session.close().await.unwrap();
        router.close().await.unwrap();
    }

    #[tokio::test(flavor = "multi_thread")]
    async fn waiting_for_a_router_stops_on_shutdown() {
        let port = free_loopback_port().unwrap();
        let client = NetworkArgs::loopback(Mode::Client, None, Some(format!("tcp/127.0.0.1:{port}")))
            .config(Mode::Client)
            .unwrap();
        let stop = tokio::time::sleep(std::time::Duration::from_millis(300));
        let opened = tokio::time::timeout(
            std::time::Duration::from_secs(30),
            open_patiently(client, stop, |_, _| {}),
        )
        .await
        .expect("returns after the shutdown");
        assert!(opened.is_none());
    }

    #[test]
    fn only_loopback_endpoints_count_as_loopback() {
        for e in [
            "tcp/127.0.0.1:7447",
            "tls/127.0.0.2:7447",
            "tcp/[::1]:7447",
            "tcp/localhost:7447",
            "tcp/127.0.0.1:7447#iface=lo",
        ] {
            assert!(is_loopback_endpoint(e), "{e}");
        }
        for e in [
            "tcp/0.0.0.0:7447",
            "tcp/[::]:0",
            "tcp/192.168.1.10:7447",
            "tls/robot.local:7447",
            "udp/10.0.0.1:7447",
        ] {
            assert!(!is_loopback_endpoint(e), "{e}");
        }
    }

    #[test]
    fn without_credentials_a_non_loopback_endpoint_is_refused_unless_insecure() {
        let open = NetworkArgs::loopback(Mode::Router, Some("tcp/0.0.0.0:7447".into()), None);
        let err = open.config(Mode::Router).unwrap_err().to_string();
        assert!(err.contains("--identity") && err.contains("--insecure"), "{err}");
        let connect = NetworkArgs::loopback(Mode::Client, None, Some("tcp/192.168.1.10:7447".into()));
        assert!(connect.config(Mode::Client).is_err());
        let insecure = NetworkArgs {
            insecure: true,
            ..open.clone()
        };
        assert!(insecure.config(Mode::Router).is_ok());
        let scouting = NetworkArgs {
            multicast_scouting: true,
            ..NetworkArgs::default()
        };
        assert!(scouting.config(Mode::Peer).is_err());
    }

    #[test]
    fn a_process_listens_only_where_told_and_bounds_what_it_reassembles() {
        let peer = NetworkArgs::default().config(Mode::Peer).unwrap();
        assert_eq!(peer.get_json("listen/endpoints").unwrap().replace(' ', ""), "[]");
        let router = NetworkArgs::default().config(Mode::Router).unwrap();
        assert!(router
            .get_json("listen/endpoints")
            .unwrap()
            .contains(DEFAULT_ROUTER_LISTEN));
        assert_eq!(
            peer.get_json("transport/link/rx/max_message_size").unwrap(),
            MAX_ZENOH_MESSAGE_BYTES.to_string()
        );
    }
}
