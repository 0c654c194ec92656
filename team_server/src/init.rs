//! `team_server init-team`: a team's credentials, issued by the team itself.
//!
//! One folder per machine, to be copied to it as it is:
//!
//! | folder | what | where it goes |
//! |---|---|---|
//! | `team.toml` | the roster: the server's and every robot's public key | every machine has a copy in its folder |
//! | `authority/` | the team authority's certificate and private key | nowhere: keep it offline, it issues certificates |
//! | `server/` | the server's identity, certificate, key, the Zenoh users its router admits | the sideline machine |
//! | `robot<P>/` | player P's identity, certificate and key | robot P |
//!
//! An identity (`identity.toml`) holds the machine's Ed25519 key, a robot's
//! MAC key (its messages to the server carry a MAC, the server's are signed)
//! and its Zenoh user and password; the server's folder also holds every
//! robot's MAC key (`robot_mac_keys.toml`); the certificates are
//! the team authority's (ECDSA P-256) for mutual TLS, named after the Zenoh
//! user (`t5-robot3`). Secret files are written readable by their owner only.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use protocol::auth::{Identity, MacKeys, Roster, IDENTITY_FILE, MAC_KEYS_FILE, ROSTER_FILE, SERVER};
use protocol::net::{zenoh_user, CA_FILE, CERT_FILE, KEY_FILE, USERS_FILE};
use rcgen::{BasicConstraints, CertificateParams, DnType, IsCa, Issuer, KeyPair, KeyUsagePurpose};

/// What to issue.
#[derive(Clone, Debug)]
pub struct InitTeam {
    pub team: u8,
    /// Player numbers, 1 to 20.
    pub players: Vec<u8>,
    /// Names and addresses the server's certificate is valid for (robots
    /// check the server's name when they connect with TLS).
    pub server_names: Vec<String>,
}

/// The folder of a speaker: `server` or `robot<P>`.
pub fn folder_name(speaker: u8) -> String {
    if speaker == SERVER {
        "server".to_string()
    } else {
        format!("robot{speaker}")
    }
}

/// Parses `1-5`, `1,2,7` or `1-5,7` into player numbers 1 to 20.
pub fn parse_players(text: &str) -> anyhow::Result<Vec<u8>> {
    let mut players = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (a, b) = match part.split_once('-') {
            Some((a, b)) => (a.trim(), b.trim()),
            None => (part, part),
        };
        let (a, b): (u8, u8) = (
            a.parse().with_context(|| format!("player {a:?}"))?,
            b.parse().with_context(|| format!("player {b:?}"))?,
        );
        if a == 0 || b > protocol::MAX_PLAYER || a > b {
            bail!(
                "players {part:?}: numbers from 1 to {} in rising order",
                protocol::MAX_PLAYER
            );
        }
        players.extend(a..=b);
    }
    players.sort_unstable();
    players.dedup();
    if players.is_empty() {
        bail!("no players in {text:?}");
    }
    Ok(players)
}

fn write_file(path: &Path, text: &str, secret: bool) -> anyhow::Result<()> {
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(if secret { 0o600 } else { 0o644 });
    }
    let mut file = options
        .open(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    file.write_all(text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

fn password() -> anyhow::Result<String> {
    Ok(hex::encode(protocol::auth::random_bytes()?))
}

/// Writes the team's credentials into `dir`, which must not exist or be
/// empty; returns the folders written.
pub fn init_team(options: &InitTeam, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    if dir.exists()
        && std::fs::read_dir(dir)
            .with_context(|| format!("cannot read {}", dir.display()))?
            .next()
            .is_some()
    {
        bail!(
            "{} is not empty: init-team never overwrites credentials (a new run makes new keys that the robots do not have)",
            dir.display()
        );
    }
    if options.players.is_empty() {
        bail!("no players");
    }
    let team = options.team;
    let speakers: Vec<u8> = std::iter::once(SERVER)
        .chain(options.players.iter().copied())
        .collect();
    let mut identities = BTreeMap::new();
    for &s in &speakers {
        let id = Identity::generate(team, s)?.with_zenoh_user(zenoh_user(team, s), password()?);
        identities.insert(s, id);
    }
    let server_key = identities[&SERVER].public_key();
    let roster = Roster::new(
        team,
        server_key,
        options
            .players
            .iter()
            .map(|p| (*p, identities[p].public_key()))
            .collect(),
    );

    // The team authority.
    let mut ca = CertificateParams::new(Vec::<String>::new())?;
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.distinguished_name.push(
        DnType::CommonName,
        format!("SPL team {team} room awareness authority"),
    );
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
    let ca_key = KeyPair::generate()?;
    let ca_cert = ca.self_signed(&ca_key)?;
    let ca_pem = ca_cert.pem();
    let ca_key_pem = ca_key.serialize_pem();
    let issuer = Issuer::new(ca, ca_key);

    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    write_file(&dir.join(ROSTER_FILE), &roster.to_toml(), false)?;
    let authority = dir.join("authority");
    std::fs::create_dir(&authority)?;
    write_file(&authority.join(CA_FILE), &ca_pem, false)?;
    write_file(&authority.join("ca-key.pem"), &ca_key_pem, true)?;

    let team_message_key = protocol::auth::generate_team_message_key()?;
    let mut written = Vec::new();
    for (&s, id) in &identities {
        let folder = dir.join(folder_name(s));
        std::fs::create_dir(&folder).with_context(|| format!("cannot create {}", folder.display()))?;
        write_file(&folder.join(IDENTITY_FILE), &id.to_toml(), true)?;
        write_file(&folder.join(ROSTER_FILE), &roster.to_toml(), false)?;
        write_file(&folder.join(CA_FILE), &ca_pem, false)?;
        let user = zenoh_user(team, s);
        let names = if s == SERVER {
            options.server_names.clone()
        } else {
            vec![user.clone()]
        };
        let mut leaf = CertificateParams::new(names)?;
        leaf.distinguished_name.push(DnType::CommonName, user);
        leaf.is_ca = IsCa::ExplicitNoCa;
        let key = KeyPair::generate()?;
        let cert = leaf.signed_by(&key, &issuer)?;
        write_file(&folder.join(CERT_FILE), &cert.pem(), false)?;
        write_file(&folder.join(KEY_FILE), &key.serialize_pem(), true)?;
        if s == SERVER {
            let users: String = identities
                .values()
                .filter_map(|i| i.zenoh_user())
                .map(|(u, p)| format!("{u}:{p}\n"))
                .collect();
            write_file(&folder.join(USERS_FILE), &users, true)?;
            let mac_keys = MacKeys::of(identities.values());
            write_file(&folder.join(MAC_KEYS_FILE), &mac_keys.to_toml(team), true)?;
        } else {
            write_file(
                &folder.join(protocol::auth::TEAM_MESSAGE_KEY_FILE),
                &protocol::auth::team_message_key_toml(team, &team_message_key),
                true,
            )?;
        }
        written.push(folder);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::auth::Credentials;

    #[test]
    fn player_lists_parse_as_ranges_and_lists() {
        assert_eq!(parse_players("1-5").unwrap(), vec![1, 2, 3, 4, 5]);
        assert_eq!(parse_players("1-3,7, 2").unwrap(), vec![1, 2, 3, 7]);
        for bad in ["0-3", "3-1", "1-21", "x", ""] {
            assert!(parse_players(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn init_team_writes_a_folder_per_machine_whose_credentials_load_and_belong_together() {
        let dir = std::env::temp_dir().join(format!("init_team_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let options = InitTeam {
            team: 5,
            players: vec![1, 2, 3],
            server_names: vec!["localhost".into(), "127.0.0.1".into()],
        };
        let folders = init_team(&options, &dir).unwrap();
        assert_eq!(folders.len(), 4);
        let server = Credentials::load(&dir.join("server")).unwrap();
        assert_eq!(server.identity.speaker(), SERVER);
        assert_eq!(server.identity.zenoh_user().map(|(u, _)| u), Some("t5-server"));
        assert!((1..=3).all(|p| server.mac_keys.key(p).is_some()));
        for p in 1..=3 {
            let robot = Credentials::load(&dir.join(format!("robot{p}"))).unwrap();
            assert_eq!(robot.identity.speaker(), p);
            assert_eq!(robot.roster, server.roster);
            assert!(dir.join(format!("robot{p}")).join(KEY_FILE).exists());
        }
        // One team-message key, the same in every robot's folder, none on the
        // server (it takes no part in a match); another team's number is refused.
        let keys: Vec<[u8; 32]> = (1..=3)
            .map(|p| protocol::auth::load_team_message_key(&dir.join(format!("robot{p}")), 5).unwrap())
            .collect();
        assert!(keys.iter().all(|k| *k == keys[0]) && keys[0] != [0; 32]);
        assert!(protocol::auth::load_team_message_key(&dir.join("robot1"), 6).is_err());
        assert!(!dir
            .join("server")
            .join(protocol::auth::TEAM_MESSAGE_KEY_FILE)
            .exists());
        let users = std::fs::read_to_string(dir.join("server").join(USERS_FILE)).unwrap();
        assert_eq!(users.lines().count(), 4);
        assert!(users.contains("t5-robot3:"));
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(dir.join("robot2").join(IDENTITY_FILE))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o077, 0, "a secret readable by others: {mode:o}");
        }
        // Never over existing credentials.
        let again = init_team(&options, &dir).unwrap_err().to_string();
        assert!(again.contains("not empty"), "{again}");
        std::fs::remove_dir_all(dir).ok();
    }
}
