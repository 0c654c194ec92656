//! Who may speak for a team, and how a receiver knows that a message is theirs,
//! unaltered and new.
//!
//! Every robot and the team server has an identity of its own: an Ed25519 key
//! pair ([`Identity`]), and every robot a MAC key that only it and the server
//! hold ([`MacKeys`]). The team's [`Roster`] lists the public key of the server
//! and of every robot; `team_server init-team` writes all of them.
//!
//! A sender's [`Sealer`] authenticates each encoded [`Envelope`], binding it to
//! the key expression it is published on (so a message cannot be moved to
//! another key):
//! * the server, whose messages every robot must check and none may forge,
//!   signs them (Ed25519ph, RFC 8032, the key expression as the context; 64
//!   bytes after the envelope);
//! * a robot, whose messages only the server (and its own agent, for the frames
//!   of its own software) check, appends a keyed BLAKE3 MAC with its own MAC
//!   key over the key expression and the envelope (32 bytes): a hundred times
//!   cheaper than a signature, and robot 3 cannot forge robot 4's messages
//!   because it does not have robot 4's key.
//!
//! A receiver's [`Opener`] checks, in this order: the signature or MAC of the
//! speaker the key expression names (a robot's `robot/{p}/…` keys: player `p`;
//! the server's keys: the server), the envelope (see [`crate::decode`]), that the envelope
//! names the same speaker, that the sender's wall clock is within
//! `max_skew_ms` of the receiver's, and that the sequence number is new in a
//! window of the last [`WINDOW`] per speaker and key. Anything else is a typed
//! [`Refused`], counted by the receiver.
//!
//! Sequence numbers are the sender's wall clock in microseconds when that is
//! ahead of the last number sent, else the last one plus one: they grow across
//! restarts of the sender without any state on disk.
//!
//! Without credentials ([`Opener::insecure`], [`Sealer::insecure`]) messages
//! carry no signature and anyone can speak for anyone; freshness is still
//! checked. The binaries allow that only on loopback or with `--insecure`.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use ed25519_dalek::{Digest, Sha512, Signature, SigningKey, VerifyingKey};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::{decode, encode, Body, Envelope, ProtocolError, MAX_MESSAGE_BYTES, MAX_PLAYER};

/// Bytes of the signature after an envelope the server signed.
pub const SIGNATURE_BYTES: usize = 64;
/// Bytes of the MAC after an envelope a robot sent.
pub const MAC_BYTES: usize = 32;
/// The file name of the robots' MAC keys in the server's credentials folder.
pub const MAC_KEYS_FILE: &str = "robot_mac_keys.toml";
/// The team's key for team-message parts in official games
/// ([`crate::team_part`]), in every robot's folder.
pub const TEAM_MESSAGE_KEY_FILE: &str = "team_message_key.toml";
/// The speaker number of the team server (robots are 1 to [`MAX_PLAYER`]).
pub const SERVER: u8 = 0;
/// How many sequence numbers below the highest one seen are still accepted
/// once each (messages overtaking each other).
pub const WINDOW: u64 = 128;
/// The default bound on the difference of sender's and receiver's wall clocks.
pub const DEFAULT_MAX_SKEW_MS: u64 = 10_000;

/// The file name of the roster in a credentials folder.
pub const ROSTER_FILE: &str = "team.toml";
/// The file name of the secret identity in a credentials folder.
pub const IDENTITY_FILE: &str = "identity.toml";

/// Why credentials could not be made, read or written.
#[derive(Debug, Error)]
pub enum AuthError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Format { path: String, message: String },
    #[error("no randomness from the operating system: {0}")]
    Random(String),
    #[error("{0}")]
    Mismatch(String),
}

fn io_error(path: &Path, source: std::io::Error) -> AuthError {
    AuthError::Io {
        path: path.display().to_string(),
        source,
    }
}

fn format_error(path: &Path, message: impl std::fmt::Display) -> AuthError {
    AuthError::Format {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

/// Who a speaker number is, for messages: `server` or `player 3`.
pub fn speaker_name(speaker: u8) -> String {
    if speaker == SERVER {
        "the team server".to_string()
    } else {
        format!("player {speaker}")
    }
}

/// 32 secret bytes from 64 hexadecimal digits.
fn secret_from_hex(text: &str) -> Option<[u8; 32]> {
    hex::decode(text.trim()).ok()?.try_into().ok()
}

/// The robots' MAC keys: the server's secret, one per player.
#[derive(Clone, Default, PartialEq, Eq)]
pub struct MacKeys {
    keys: BTreeMap<u8, [u8; 32]>,
}

impl std::fmt::Debug for MacKeys {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never the keys.
        f.debug_struct("MacKeys")
            .field("players", &self.keys.keys().collect::<Vec<_>>())
            .finish()
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MacKeysFile {
    team: u8,
    #[serde(default)]
    robot: Vec<MacKeyEntry>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MacKeyEntry {
    player: u8,
    key: String,
}

impl MacKeys {
    /// The MAC keys of these robots' identities.
    pub fn of<'a>(identities: impl IntoIterator<Item = &'a Identity>) -> Self {
        Self {
            keys: identities
                .into_iter()
                .filter_map(|i| Some((i.speaker, *i.mac_key.as_ref()?)))
                .collect(),
        }
    }

    pub fn key(&self, player: u8) -> Option<&[u8; 32]> {
        self.keys.get(&player)
    }

    /// As TOML, for the server's folder (write it readable by its owner only).
    pub fn to_toml(&self, team: u8) -> String {
        let file = MacKeysFile {
            team,
            robot: self
                .keys
                .iter()
                .map(|(p, k)| MacKeyEntry {
                    player: *p,
                    key: hex::encode(k),
                })
                .collect(),
        };
        format!(
            "# The MAC keys of team {team}'s robots: the server's secret, keep it on that machine only.\n{}",
            toml::to_string(&file).unwrap_or_default()
        )
    }

    pub fn load(path: &Path, team: u8) -> Result<Self, AuthError> {
        let text = std::fs::read_to_string(path).map_err(|e| io_error(path, e))?;
        let file: MacKeysFile = toml::from_str(&text).map_err(|e| format_error(path, e))?;
        if file.team != team {
            return Err(format_error(
                path,
                format!("keys of team {}, not {team}", file.team),
            ));
        }
        let mut keys = BTreeMap::new();
        for r in file.robot {
            let key = secret_from_hex(&r.key).ok_or_else(|| {
                format_error(
                    path,
                    format!("player {}: 64 hexadecimal digits expected", r.player),
                )
            })?;
            if !(1..=MAX_PLAYER).contains(&r.player) || keys.insert(r.player, key).is_some() {
                return Err(format_error(
                    path,
                    format!("player {} out of range or twice", r.player),
                ));
            }
        }
        Ok(Self { keys })
    }
}

/// The MAC of a robot's message on `key`: keyed BLAKE3 over the key
/// expression's length and bytes, then the envelope.
fn mac(mac_key: &[u8; 32], key: &str, envelope: &[u8]) -> blake3::Hash {
    let mut h = blake3::Hasher::new_keyed(mac_key);
    h.update(&(key.len() as u64).to_le_bytes());
    h.update(key.as_bytes());
    h.update(envelope);
    h.finalize()
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TeamMessageKeyFile {
    team: u8,
    key: String,
}

/// A new random team-message key.
pub fn generate_team_message_key() -> Result<[u8; 32], AuthError> {
    let mut key = [0u8; 32];
    getrandom::fill(&mut key).map_err(|e| AuthError::Random(e.to_string()))?;
    Ok(key)
}

/// The team-message key file's text.
pub fn team_message_key_toml(team: u8, key: &[u8; 32]) -> String {
    format!(
        "# The team's key for the room awareness's part of team messages (official games).\n\
         # Every robot of the team has the same; keep it secret.\n\
         team = {team}\nkey = \"{}\"\n",
        hex::encode(key)
    )
}

/// Reads team `team`'s team-message key from a credentials folder.
pub fn load_team_message_key(dir: &Path, team: u8) -> Result<[u8; 32], AuthError> {
    let path = dir.join(TEAM_MESSAGE_KEY_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| io_error(&path, e))?;
    let file: TeamMessageKeyFile = toml::from_str(&text).map_err(|e| format_error(&path, e))?;
    if file.team != team {
        return Err(format_error(
            &path,
            format!("the key of team {}, not {team}", file.team),
        ));
    }
    secret_from_hex(&file.key).ok_or_else(|| format_error(&path, "key: 64 hexadecimal digits expected"))
}

/// A public key as written in a roster: 64 hexadecimal digits.
fn key_hex(key: &VerifyingKey) -> String {
    hex::encode(key.to_bytes())
}

fn key_from_hex(text: &str) -> Result<VerifyingKey, String> {
    let bytes: [u8; 32] = hex::decode(text.trim())
        .map_err(|e| format!("not a hexadecimal key: {e}"))?
        .try_into()
        .map_err(|_| "a key has 64 hexadecimal digits".to_string())?;
    VerifyingKey::from_bytes(&bytes).map_err(|e| format!("not an Ed25519 public key: {e}"))
}

/// The first 16 hexadecimal digits of SHA-512 over a public key: short enough
/// for logs and model files, long enough to tell keys apart.
pub fn fingerprint(key: &VerifyingKey) -> String {
    let digest = Sha512::digest(key.to_bytes());
    hex::encode(&digest[..8])
}

/// One robot's or the server's secret identity.
#[derive(Clone)]
pub struct Identity {
    team: u8,
    speaker: u8,
    key: SigningKey,
    /// A robot's MAC key (shared with the server only); `None` for the server.
    mac_key: Option<[u8; 32]>,
    /// The Zenoh user and password of this identity, if the team uses them.
    zenoh_user: Option<(String, String)>,
}

impl std::fmt::Debug for Identity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never the secret.
        f.debug_struct("Identity")
            .field("team", &self.team)
            .field("speaker", &self.speaker)
            .field("public", &fingerprint(&self.key.verifying_key()))
            .finish()
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct IdentityFile {
    team: u8,
    /// 0: the team server; 1 to 20: that player.
    player: u8,
    secret: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mac_key: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    zenoh_user: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    zenoh_password: Option<String>,
}

/// 32 bytes from the operating system's randomness.
pub fn random_bytes() -> Result<[u8; 32], AuthError> {
    let mut bytes = [0u8; 32];
    getrandom::fill(&mut bytes).map_err(|e| AuthError::Random(e.to_string()))?;
    Ok(bytes)
}

impl Identity {
    /// A new identity with a fresh key from the operating system's randomness.
    pub fn generate(team: u8, speaker: u8) -> Result<Self, AuthError> {
        if speaker > MAX_PLAYER {
            return Err(AuthError::Mismatch(format!(
                "player {speaker} out of range 1..={MAX_PLAYER}"
            )));
        }
        Ok(Self {
            team,
            speaker,
            key: SigningKey::from_bytes(&random_bytes()?),
            mac_key: if speaker == SERVER {
                None
            } else {
                Some(random_bytes()?)
            },
            zenoh_user: None,
        })
    }

    /// The same identity with a Zenoh user name and password.
    pub fn with_zenoh_user(mut self, user: String, password: String) -> Self {
        self.zenoh_user = Some((user, password));
        self
    }

    pub fn team(&self) -> u8 {
        self.team
    }

    /// [`SERVER`] or the player number.
    pub fn speaker(&self) -> u8 {
        self.speaker
    }

    pub fn public_key(&self) -> VerifyingKey {
        self.key.verifying_key()
    }

    /// A robot's MAC key.
    pub fn mac_key(&self) -> Option<&[u8; 32]> {
        self.mac_key.as_ref()
    }

    /// The Zenoh user name and password, if any.
    pub fn zenoh_user(&self) -> Option<(&str, &str)> {
        self.zenoh_user.as_ref().map(|(u, p)| (u.as_str(), p.as_str()))
    }

    /// The secret identity as TOML (write it readable by its owner only).
    pub fn to_toml(&self) -> String {
        let file = IdentityFile {
            team: self.team,
            player: self.speaker,
            secret: hex::encode(self.key.to_bytes()),
            mac_key: self.mac_key.map(hex::encode),
            zenoh_user: self.zenoh_user.as_ref().map(|(u, _)| u.clone()),
            zenoh_password: self.zenoh_user.as_ref().map(|(_, p)| p.clone()),
        };
        format!(
            "# The secret identity of {} of team {}: keep it on that machine only.\n{}",
            speaker_name(self.speaker),
            self.team,
            toml::to_string(&file).unwrap_or_default()
        )
    }

    /// Reads an identity file.
    pub fn load(path: &Path) -> Result<Self, AuthError> {
        let text = std::fs::read_to_string(path).map_err(|e| io_error(path, e))?;
        let file: IdentityFile = toml::from_str(&text).map_err(|e| format_error(path, e))?;
        if file.player > MAX_PLAYER {
            return Err(format_error(
                path,
                format!("player {} out of range 0..={MAX_PLAYER}", file.player),
            ));
        }
        let secret = secret_from_hex(&file.secret)
            .ok_or_else(|| format_error(path, "secret: 64 hexadecimal digits expected"))?;
        let mac_key = match &file.mac_key {
            Some(k) => Some(
                secret_from_hex(k)
                    .ok_or_else(|| format_error(path, "mac_key: 64 hexadecimal digits expected"))?,
            ),
            None => None,
        };
        if file.player != SERVER && mac_key.is_none() {
            return Err(format_error(path, "a robot's identity needs its mac_key"));
        }
        let zenoh_user = match (file.zenoh_user, file.zenoh_password) {
            (Some(u), Some(p)) => Some((u, p)),
            (None, None) => None,
            _ => return Err(format_error(path, "zenoh_user and zenoh_password go together")),
        };
        Ok(Self {
            team: file.team,
            speaker: file.player,
            key: SigningKey::from_bytes(&secret),
            mac_key,
            zenoh_user,
        })
    }
}

/// The public keys of a team's server and robots.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Roster {
    team: u8,
    server: VerifyingKey,
    players: BTreeMap<u8, VerifyingKey>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RosterFile {
    team: u8,
    server: String,
    #[serde(default)]
    robot: Vec<RosterEntry>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RosterEntry {
    player: u8,
    key: String,
}

impl Roster {
    /// A roster of a server and robots; every identity must be of `team`.
    pub fn new(team: u8, server: VerifyingKey, players: BTreeMap<u8, VerifyingKey>) -> Self {
        Self {
            team,
            server,
            players,
        }
    }

    pub fn team(&self) -> u8 {
        self.team
    }

    /// The key of a speaker ([`SERVER`] or a player), if on the roster.
    pub fn key(&self, speaker: u8) -> Option<&VerifyingKey> {
        if speaker == SERVER {
            Some(&self.server)
        } else {
            self.players.get(&speaker)
        }
    }

    /// The players on the roster.
    pub fn players(&self) -> impl Iterator<Item = u8> + '_ {
        self.players.keys().copied()
    }

    /// Whether a player is on the roster.
    pub fn has_player(&self, player: u8) -> bool {
        self.players.contains_key(&player)
    }

    pub fn to_toml(&self) -> String {
        let file = RosterFile {
            team: self.team,
            server: key_hex(&self.server),
            robot: self
                .players
                .iter()
                .map(|(p, k)| RosterEntry {
                    player: *p,
                    key: key_hex(k),
                })
                .collect(),
        };
        format!(
            "# The public keys of team {}'s server and robots (written by `team_server init-team`).\n# Only these may speak for the team; copy this file to the server and every robot.\n{}",
            self.team,
            toml::to_string(&file).unwrap_or_default()
        )
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self, AuthError> {
        let file: RosterFile = toml::from_str(text).map_err(|e| format_error(path, e))?;
        let server = key_from_hex(&file.server).map_err(|e| format_error(path, format!("server: {e}")))?;
        let mut players = BTreeMap::new();
        for r in file.robot {
            if !(1..=MAX_PLAYER).contains(&r.player) {
                return Err(format_error(
                    path,
                    format!("player {} out of range 1..={MAX_PLAYER}", r.player),
                ));
            }
            let key =
                key_from_hex(&r.key).map_err(|e| format_error(path, format!("player {}: {e}", r.player)))?;
            if players.insert(r.player, key).is_some() {
                return Err(format_error(path, format!("player {} listed twice", r.player)));
            }
        }
        Ok(Self {
            team: file.team,
            server,
            players,
        })
    }

    pub fn load(path: &Path) -> Result<Self, AuthError> {
        let text = std::fs::read_to_string(path).map_err(|e| io_error(path, e))?;
        Self::parse(&text, path)
    }
}

/// A machine's credentials: its identity and its team's roster.
#[derive(Clone, Debug)]
pub struct Credentials {
    pub identity: Identity,
    pub roster: Roster,
    /// The robots' MAC keys the holder checks: all of them on the server, the
    /// robot's own on a robot (for its own software's frames).
    pub mac_keys: MacKeys,
    /// The folder they were read from (TLS files live there too), if any.
    pub dir: Option<PathBuf>,
}

impl Credentials {
    /// Reads `identity.toml` and `team.toml` from a folder written by
    /// `team_server init-team`, and checks that they belong together.
    pub fn load(dir: &Path) -> Result<Self, AuthError> {
        let identity = Identity::load(&dir.join(IDENTITY_FILE))?;
        let roster = Roster::load(&dir.join(ROSTER_FILE))?;
        let mac_keys = if identity.speaker == SERVER {
            MacKeys::load(&dir.join(MAC_KEYS_FILE), identity.team)?
        } else {
            MacKeys::of([&identity])
        };
        let c = Self {
            identity,
            roster,
            mac_keys,
            dir: Some(dir.to_path_buf()),
        };
        c.check()
            .map_err(|m| AuthError::Mismatch(format!("{}: {m}", dir.display())))?;
        Ok(c)
    }

    /// Whether these are the credentials of `speaker` of team `team` (a node
    /// refuses to start with another machine's folder).
    pub fn check_speaker(&self, team: u8, speaker: u8) -> Result<(), String> {
        let (t, s) = (self.identity.team, self.identity.speaker);
        if (t, s) == (team, speaker) {
            Ok(())
        } else {
            Err(format!(
                "the credentials are of {} of team {t}, this is {} of team {team}",
                speaker_name(s),
                speaker_name(speaker)
            ))
        }
    }

    /// Whether the identity is on the roster with its own key.
    pub fn check(&self) -> Result<(), String> {
        let (team, speaker) = (self.identity.team, self.identity.speaker);
        if team != self.roster.team {
            return Err(format!(
                "the identity is of team {team}, the roster of team {}",
                self.roster.team
            ));
        }
        match self.roster.key(speaker) {
            Some(k) if *k == self.identity.public_key() => Ok(()),
            Some(_) => Err(format!(
                "the roster has another key for {}: identity and roster are from different `init-team` runs",
                speaker_name(speaker)
            )),
            None => Err(format!("{} is not on the roster", speaker_name(speaker))),
        }
    }
}

/// Throwaway credentials for a whole team (the simulator, the demo, tests): the
/// server's and those of players `players`.
pub struct TeamKeys {
    pub roster: Roster,
    pub server: Identity,
    pub players: BTreeMap<u8, Identity>,
}

impl TeamKeys {
    pub fn generate(team: u8, players: impl IntoIterator<Item = u8>) -> Result<Self, AuthError> {
        let server = Identity::generate(team, SERVER)?;
        let mut ids = BTreeMap::new();
        for p in players {
            if !(1..=MAX_PLAYER).contains(&p) {
                return Err(AuthError::Mismatch(format!(
                    "player {p} out of range 1..={MAX_PLAYER}"
                )));
            }
            ids.insert(p, Identity::generate(team, p)?);
        }
        let roster = Roster::new(
            team,
            server.public_key(),
            ids.iter().map(|(p, i)| (*p, i.public_key())).collect(),
        );
        Ok(Self {
            roster,
            server,
            players: ids,
        })
    }

    /// Every robot's MAC key (what the server checks with).
    pub fn mac_keys(&self) -> MacKeys {
        MacKeys::of(self.players.values())
    }

    /// The credentials of a speaker ([`SERVER`] or a player).
    pub fn credentials(&self, speaker: u8) -> Option<Credentials> {
        let (identity, mac_keys) = if speaker == SERVER {
            (self.server.clone(), MacKeys::of(self.players.values()))
        } else {
            let id = self.players.get(&speaker)?.clone();
            let own = MacKeys::of([&id]);
            (id, own)
        };
        Some(Credentials {
            identity,
            roster: self.roster.clone(),
            mac_keys,
            dir: None,
        })
    }
}

/// The wall clock in milliseconds since 1970 (0 before).
pub fn wall_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// The hash that is signed: SHA-512 of the envelope's bytes (Ed25519ph), with
/// the key expression as the signature's context.
fn prehash(envelope: &[u8]) -> Sha512 {
    let mut h = Sha512::new();
    h.update(envelope);
    h
}

/// The sending side: numbers, stamps and (with an identity) signs messages.
#[derive(Debug)]
pub struct Sealer {
    team: u8,
    speaker: u8,
    identity: Option<Identity>,
    last_sequence: u64,
}

impl Sealer {
    /// Authenticates with `identity`: a robot's messages with its MAC key, the
    /// server's with its signature.
    pub fn signed(identity: Identity) -> Self {
        Self {
            team: identity.team,
            speaker: identity.speaker,
            identity: Some(identity),
            last_sequence: 0,
        }
    }

    /// No signature (loopback or `--insecure` only).
    pub fn insecure(team: u8, speaker: u8) -> Self {
        Self {
            team,
            speaker,
            identity: None,
            last_sequence: 0,
        }
    }

    /// With credentials if any, else insecure.
    pub fn new(team: u8, speaker: u8, credentials: Option<&Credentials>) -> Self {
        match credentials {
            Some(c) => Self::signed(c.identity.clone()),
            None => Self::insecure(team, speaker),
        }
    }

    pub fn is_signed(&self) -> bool {
        self.identity.is_some()
    }

    /// The wire bytes of `body` published on `key`: `time_ms` on the sender's
    /// own clock (the frames' clock of a robot), `wall_ms` its wall clock.
    pub fn seal(
        &mut self,
        key: &str,
        time_ms: u64,
        wall_ms: u64,
        body: Body,
    ) -> Result<Vec<u8>, ProtocolError> {
        let sequence = (self.last_sequence + 1).max(wall_ms.saturating_mul(1000));
        self.last_sequence = sequence;
        let mut envelope = Envelope::new(self.team, self.speaker, time_ms, body);
        envelope.sequence = sequence;
        envelope.wall_ms = wall_ms;
        let mut bytes = encode(&envelope)?;
        match self.identity.as_ref().map(|i| (i, i.mac_key.as_ref())) {
            Some((_, Some(mac_key))) => {
                let tag = mac(mac_key, key, &bytes);
                bytes.extend_from_slice(tag.as_bytes());
            }
            Some((identity, None)) => {
                let context = key.as_bytes();
                if context.len() > 255 {
                    return Err(ProtocolError::Encode(format!(
                        "key expression {key} longer than 255 bytes"
                    )));
                }
                let signature = identity
                    .key
                    .sign_prehashed(prehash(&bytes), Some(context))
                    .map_err(|e| ProtocolError::Encode(e.to_string()))?;
                bytes.extend_from_slice(&signature.to_bytes());
            }
            None => {}
        }
        Ok(bytes)
    }
}

/// Why a received message was refused.
#[derive(Debug, Error, PartialEq)]
pub enum Refused {
    #[error("{0}")]
    Invalid(#[from] ProtocolError),
    #[error("{} is not on the team's roster (or this receiver has no key to check it)", speaker_name(*.0))]
    NotOnRoster(u8),
    #[error("no valid signature or MAC of {} (a forgery, a rewritten message, or a sender without credentials)", speaker_name(*.0))]
    BadSignature(u8),
    #[error("published on a key of {}, signed as {}", speaker_name(*key), speaker_name(*envelope))]
    WrongSpeaker { key: u8, envelope: u8 },
    #[error("the sender's clock is {ahead_ms} ms ahead of this one (at most {max_ms} ms either way; set the clocks)")]
    Stale { ahead_ms: i64, max_ms: u64 },
    #[error("sequence number {0} seen before or too old: a replay")]
    Replayed(u64),
}

/// The sequence numbers a speaker used on one key.
#[derive(Clone, Copy, Debug, Default)]
struct Window {
    highest: u64,
    /// Bit `i`: `highest - i` was seen.
    seen: u128,
}

impl Window {
    /// Whether `sequence` is new (and if so, notes it).
    fn accept(&mut self, sequence: u64) -> bool {
        if self.seen == 0 || sequence > self.highest {
            let shift = if self.seen == 0 {
                WINDOW
            } else {
                sequence - self.highest
            };
            self.seen = if shift >= WINDOW { 0 } else { self.seen << shift };
            self.seen |= 1;
            self.highest = sequence;
            return true;
        }
        let back = self.highest - sequence;
        if back >= WINDOW || self.seen & (1 << back) != 0 {
            return false;
        }
        self.seen |= 1 << back;
        true
    }
}

/// What an [`Opener`] refused, by reason.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct OpenerCounters {
    pub opened: u64,
    pub invalid: u64,
    pub not_on_roster: u64,
    pub bad_signature: u64,
    pub wrong_speaker: u64,
    pub stale: u64,
    pub replayed: u64,
}

/// The receiving side: checks signature, envelope, speaker, time and sequence.
#[derive(Debug)]
pub struct Opener {
    team: u8,
    roster: Option<Roster>,
    mac_keys: MacKeys,
    max_skew_ms: u64,
    windows: HashMap<(u8, String), Window>,
    counters: OpenerCounters,
}

/// A message that passed every check.
#[derive(Debug)]
pub struct Opened<'a> {
    pub envelope: Envelope,
    /// The envelope's bytes without the signature (what a recording keeps).
    pub inner: &'a [u8],
}

impl Opener {
    /// Accepts only messages the server signed (its key on the roster) and
    /// messages of the robots whose MAC keys it has.
    pub fn signed(roster: Roster, mac_keys: MacKeys, max_skew_ms: u64) -> Self {
        Self {
            team: roster.team,
            roster: Some(roster),
            mac_keys,
            max_skew_ms,
            windows: HashMap::new(),
            counters: OpenerCounters::default(),
        }
    }

    /// Accepts unsigned messages of `team` (loopback or `--insecure` only).
    pub fn insecure(team: u8, max_skew_ms: u64) -> Self {
        Self {
            team,
            roster: None,
            mac_keys: MacKeys::default(),
            max_skew_ms,
            windows: HashMap::new(),
            counters: OpenerCounters::default(),
        }
    }

    /// With credentials if any, else insecure.
    pub fn new(team: u8, credentials: Option<&Credentials>, max_skew_ms: u64) -> Self {
        match credentials {
            Some(c) => Self::signed(c.roster.clone(), c.mac_keys.clone(), max_skew_ms),
            None => Self::insecure(team, max_skew_ms),
        }
    }

    pub fn counters(&self) -> &OpenerCounters {
        &self.counters
    }

    /// Also checks the robots of `keys` (a tool that is several robots' own
    /// software).
    pub fn add_mac_keys(&mut self, keys: &MacKeys) {
        self.mac_keys.keys.extend(keys.keys.iter().map(|(p, k)| (*p, *k)));
    }

    /// The roster, if messages must be signed.
    pub fn roster(&self) -> Option<&Roster> {
        self.roster.as_ref()
    }

    /// Checks a message published on `key` by `speaker` (the one the key names)
    /// at the receiver's wall clock `now_wall_ms`.
    pub fn open<'a>(
        &mut self,
        key: &str,
        speaker: u8,
        bytes: &'a [u8],
        now_wall_ms: u64,
    ) -> Result<Opened<'a>, Refused> {
        let result = self.check(key, speaker, bytes, now_wall_ms);
        let c = &mut self.counters;
        match &result {
            Ok(_) => c.opened += 1,
            Err(Refused::Invalid(_)) => c.invalid += 1,
            Err(Refused::NotOnRoster(_)) => c.not_on_roster += 1,
            Err(Refused::BadSignature(_)) => c.bad_signature += 1,
            Err(Refused::WrongSpeaker { .. }) => c.wrong_speaker += 1,
            Err(Refused::Stale { .. }) => c.stale += 1,
            Err(Refused::Replayed(_)) => c.replayed += 1,
        }
        result
    }

    fn check<'a>(
        &mut self,
        key: &str,
        speaker: u8,
        bytes: &'a [u8],
        now_wall_ms: u64,
    ) -> Result<Opened<'a>, Refused> {
        if bytes.len() > MAX_MESSAGE_BYTES + SIGNATURE_BYTES {
            return Err(ProtocolError::TooLarge(bytes.len()).into());
        }
        let inner = match &self.roster {
            Some(roster) if speaker == SERVER => {
                let split = bytes
                    .len()
                    .checked_sub(SIGNATURE_BYTES)
                    .ok_or(Refused::BadSignature(speaker))?;
                let (inner, signature) = bytes.split_at(split);
                let signature: [u8; SIGNATURE_BYTES] =
                    signature.try_into().map_err(|_| Refused::BadSignature(speaker))?;
                let signature = Signature::from_bytes(&signature);
                let context = key.as_bytes();
                if context.len() > 255
                    || roster
                        .server
                        .verify_prehashed_strict(prehash(inner), Some(context), &signature)
                        .is_err()
                {
                    return Err(Refused::BadSignature(speaker));
                }
                inner
            }
            Some(roster) => {
                let mac_key = match self.mac_keys.key(speaker) {
                    Some(k) if roster.has_player(speaker) => k,
                    _ => return Err(Refused::NotOnRoster(speaker)),
                };
                let split = bytes
                    .len()
                    .checked_sub(MAC_BYTES)
                    .ok_or(Refused::BadSignature(speaker))?;
                let (inner, tag) = bytes.split_at(split);
                let tag: [u8; MAC_BYTES] = tag.try_into().map_err(|_| Refused::BadSignature(speaker))?;
                // blake3::Hash compares in constant time.
                if mac(mac_key, key, inner) != blake3::Hash::from_bytes(tag) {
                    return Err(Refused::BadSignature(speaker));
                }
                inner
            }
            None => bytes,
        };
        let envelope = decode(inner, self.team)?;
        if envelope.player != speaker {
            return Err(Refused::WrongSpeaker {
                key: speaker,
                envelope: envelope.player,
            });
        }
        let ahead_ms = envelope.wall_ms as i64 - now_wall_ms as i64;
        if ahead_ms.unsigned_abs() > self.max_skew_ms {
            return Err(Refused::Stale {
                ahead_ms,
                max_ms: self.max_skew_ms,
            });
        }
        let window = self.windows.entry((speaker, key.to_string())).or_default();
        if !window.accept(envelope.sequence) {
            return Err(Refused::Replayed(envelope.sequence));
        }
        Ok(Opened { envelope, inner })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Pose, RobotStatus};

    const NOW: u64 = 1_765_000_000_000;

    fn status() -> Body {
        Body::Status(RobotStatus {
            pose: Pose {
                x: 1.0,
                y: 2.0,
                theta: 0.5,
            },
            spread: 0.1,
            confidence_current: 0.9,
            confidence_mirrored: 0.1,
            ..RobotStatus::default()
        })
    }

    fn keys() -> TeamKeys {
        TeamKeys::generate(5, 1..=3).unwrap()
    }

    #[test]
    fn a_signed_message_opens_once_and_its_replay_is_refused() {
        let k = keys();
        let mut sealer = Sealer::signed(k.players[&2].clone());
        let mut opener = Opener::signed(k.roster.clone(), k.mac_keys(), DEFAULT_MAX_SKEW_MS);
        let key = "spl/team/5/robot/2/status";
        let bytes = sealer.seal(key, 10, NOW, status()).unwrap();
        let opened = opener.open(key, 2, &bytes, NOW + 5).unwrap();
        assert_eq!(opened.envelope.body, status());
        assert_eq!(opened.inner.len(), bytes.len() - MAC_BYTES);
        assert!(matches!(
            opener.open(key, 2, &bytes, NOW + 6),
            Err(Refused::Replayed(_))
        ));
        assert_eq!(opener.counters().replayed, 1);
        assert_eq!(opener.counters().opened, 1);
    }

    #[test]
    fn a_message_signed_by_another_robot_or_moved_to_another_key_is_refused() {
        let k = keys();
        let mut one = Sealer::signed(k.players[&1].clone());
        let mut opener = Opener::signed(k.roster.clone(), k.mac_keys(), DEFAULT_MAX_SKEW_MS);
        // Player 1 posing as player 2: its key does not verify as 2's.
        let bytes = one.seal("spl/team/5/robot/2/status", 0, NOW, status()).unwrap();
        assert!(matches!(
            opener.open("spl/team/5/robot/2/status", 2, &bytes, NOW),
            Err(Refused::BadSignature(2))
        ));
        // Signed for its own status key, republished on its ball key.
        let bytes = one.seal("spl/team/5/robot/1/status", 0, NOW, status()).unwrap();
        assert!(matches!(
            opener.open("spl/team/5/robot/1/ball", 1, &bytes, NOW),
            Err(Refused::BadSignature(1))
        ));
        // A player not on the roster.
        assert!(matches!(
            opener.open("spl/team/5/robot/9/status", 9, &bytes, NOW),
            Err(Refused::NotOnRoster(9))
        ));
    }

    #[test]
    fn a_rewritten_byte_anywhere_breaks_the_servers_signature_and_a_robots_mac() {
        let k = keys();
        for (speaker, identity, key) in [
            (SERVER, k.server.clone(), "spl/team/5/server/ball"),
            (2, k.players[&2].clone(), "spl/team/5/robot/2/status"),
        ] {
            let mut sealer = Sealer::signed(identity);
            let bytes = sealer.seal(key, 0, NOW, status()).unwrap();
            let plain = Sealer::insecure(5, speaker).seal(key, 0, NOW, status()).unwrap();
            let expected = if speaker == SERVER {
                SIGNATURE_BYTES
            } else {
                MAC_BYTES
            };
            assert_eq!(bytes.len() - plain.len(), expected, "speaker {speaker}");
            for i in 0..bytes.len() {
                let mut b = bytes.clone();
                b[i] ^= 0x40;
                let mut opener = Opener::signed(k.roster.clone(), k.mac_keys(), DEFAULT_MAX_SKEW_MS);
                assert!(
                    matches!(opener.open(key, speaker, &b, NOW), Err(Refused::BadSignature(_))),
                    "speaker {speaker}, byte {i}"
                );
            }
        }
    }

    #[test]
    fn a_robot_holds_only_its_own_mac_key_and_the_server_all_of_them() {
        let k = keys();
        let robot = k.credentials(2).unwrap();
        assert!(robot.mac_keys.key(2).is_some());
        assert!(robot.mac_keys.key(3).is_none());
        let server = k.credentials(SERVER).unwrap();
        assert!((1..=3).all(|p| server.mac_keys.key(p).is_some()));
        // Robot 2's agent cannot check (and so refuses) robot 3's messages.
        let key = "spl/team/5/robot/3/status";
        let bytes = Sealer::signed(k.players[&3].clone())
            .seal(key, 0, NOW, status())
            .unwrap();
        let mut on_robot_2 = Opener::new(5, Some(&robot), DEFAULT_MAX_SKEW_MS);
        assert!(matches!(
            on_robot_2.open(key, 3, &bytes, NOW),
            Err(Refused::NotOnRoster(3))
        ));
        let mut on_server = Opener::new(5, Some(&server), DEFAULT_MAX_SKEW_MS);
        assert!(on_server.open(key, 3, &bytes, NOW).is_ok());
        let secret = hex::encode(server.mac_keys.key(1).unwrap());
        assert!(!format!("{:?}", server.mac_keys).contains(&secret));
    }

    #[test]
    fn unsigned_messages_are_refused_by_a_signed_receiver_and_signed_ones_by_an_insecure_one() {
        let k = keys();
        let key = "spl/team/5/robot/3/status";
        let plain = Sealer::insecure(5, 3).seal(key, 0, NOW, status()).unwrap();
        let mut signed = Opener::signed(k.roster.clone(), k.mac_keys(), DEFAULT_MAX_SKEW_MS);
        assert!(matches!(
            signed.open(key, 3, &plain, NOW),
            Err(Refused::BadSignature(3))
        ));
        let mut insecure = Opener::insecure(5, DEFAULT_MAX_SKEW_MS);
        assert!(insecure.open(key, 3, &plain, NOW).is_ok());
        let sealed = Sealer::signed(k.players[&3].clone())
            .seal(key, 0, NOW, status())
            .unwrap();
        assert!(matches!(
            insecure.open(key, 3, &sealed, NOW),
            Err(Refused::Invalid(ProtocolError::Trailing(MAC_BYTES)))
        ));
    }

    #[test]
    fn a_message_from_a_clock_beyond_the_skew_is_refused_either_way() {
        let k = keys();
        let key = "spl/team/5/robot/1/status";
        let mut sealer = Sealer::signed(k.players[&1].clone());
        let mut opener = Opener::signed(k.roster.clone(), k.mac_keys(), 2_000);
        let old = sealer.seal(key, 0, NOW - 2_001, status()).unwrap();
        assert!(matches!(
            opener.open(key, 1, &old, NOW),
            Err(Refused::Stale { ahead_ms: -2001, .. })
        ));
        let future = sealer.seal(key, 0, NOW + 2_001, status()).unwrap();
        assert!(matches!(
            opener.open(key, 1, &future, NOW),
            Err(Refused::Stale { .. })
        ));
        let fine = sealer.seal(key, 0, NOW + 1_999, status()).unwrap();
        assert!(opener.open(key, 1, &fine, NOW).is_ok());
    }

    #[test]
    fn messages_overtaking_each_other_are_each_accepted_once() {
        let mut w = Window::default();
        assert!(w.accept(1000));
        assert!(w.accept(1003));
        assert!(w.accept(1001));
        assert!(!w.accept(1001));
        assert!(w.accept(1002));
        assert!(!w.accept(1003));
        assert!(w.accept(1003 + WINDOW));
        // Now 1003 is WINDOW behind: too old.
        assert!(!w.accept(1003));
        assert!(w.accept(1004));
        assert!(w.accept(u64::MAX));
        assert!(!w.accept(0));
    }

    #[test]
    fn a_restarted_sender_continues_above_its_earlier_sequence_numbers() {
        let k = keys();
        let key = "spl/team/5/robot/1/status";
        let mut opener = Opener::signed(k.roster.clone(), k.mac_keys(), DEFAULT_MAX_SKEW_MS);
        let mut first = Sealer::signed(k.players[&1].clone());
        for i in 0..500 {
            let b = first.seal(key, 0, NOW + i / 100, status()).unwrap();
            opener.open(key, 1, &b, NOW).unwrap();
        }
        // A new process a millisecond later.
        let mut again = Sealer::signed(k.players[&1].clone());
        let b = again.seal(key, 0, NOW + 6, status()).unwrap();
        assert!(opener.open(key, 1, &b, NOW + 6).is_ok());
    }

    #[test]
    fn credentials_written_as_files_read_back_and_a_foreign_roster_is_named() {
        let k = keys();
        let dir = std::env::temp_dir().join(format!("protocol_auth_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let id = k.players[&2]
            .clone()
            .with_zenoh_user("t5-robot2".into(), "pw".into());
        std::fs::write(dir.join(IDENTITY_FILE), id.to_toml()).unwrap();
        std::fs::write(dir.join(ROSTER_FILE), k.roster.to_toml()).unwrap();
        let c = Credentials::load(&dir).unwrap();
        assert_eq!(c.identity.public_key(), k.players[&2].public_key());
        assert_eq!(c.identity.zenoh_user(), Some(("t5-robot2", "pw")));
        assert_eq!(c.roster, k.roster);
        // The roster of another init-team run.
        let other = keys();
        std::fs::write(dir.join(ROSTER_FILE), other.roster.to_toml()).unwrap();
        let err = Credentials::load(&dir).unwrap_err().to_string();
        assert!(err.contains("different `init-team` runs"), "{err}");
        assert!(c.check_speaker(5, 2).is_ok());
        let err = c.check_speaker(5, 3).unwrap_err();
        assert!(err.contains("player 2") && err.contains("player 3"), "{err}");
        std::fs::write(dir.join(ROSTER_FILE), "team = 5\nserver = \"00\"\n").unwrap();
        let err = Credentials::load(&dir).unwrap_err().to_string();
        assert!(err.contains("team.toml") && err.contains("server"), "{err}");
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn an_identity_prints_no_secret() {
        let k = keys();
        let shown = format!("{:?}", k.server);
        assert!(!shown.contains(&hex::encode(k.server.key.to_bytes())), "{shown}");
    }
}
