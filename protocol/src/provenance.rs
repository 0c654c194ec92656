//! Who a venue model was learned from: the team, each contributor's player and
//! key fingerprint, and who was flagged as mirrored, in `<model>.contributors.toml`
//! beside the model file. The team server writes it with every model it saves;
//! [`Provenance::trust`] decides whether a model may be used: by the server for
//! its merge, by a robot agent for `--venue-model` before an official game.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::auth::{fingerprint, Roster};

/// Who a stored model was learned from.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    pub team: u8,
    #[serde(default)]
    pub contributor: Vec<Contributor>,
    /// Players flagged as mirrored when the file was written.
    #[serde(default)]
    pub flagged: Vec<u8>,
}

/// One robot a model was learned from.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contributor {
    pub player: u8,
    /// The fingerprint of its public key ([`protocol::auth::fingerprint`]);
    /// empty for a server without credentials.
    pub key: String,
}

impl Provenance {
    /// The provenance of a merge of `contributors`, with their keys from the
    /// roster (none without one).
    pub fn of(
        team: u8,
        contributors: &BTreeSet<u8>,
        flagged: &BTreeSet<u8>,
        roster: Option<&Roster>,
    ) -> Self {
        Self {
            team,
            contributor: contributors
                .iter()
                .map(|&player| Contributor {
                    player,
                    key: roster
                        .and_then(|r| r.key(player))
                        .map(fingerprint)
                        .unwrap_or_default(),
                })
                .collect(),
            flagged: flagged.iter().copied().collect(),
        }
    }

    /// The contributors' players.
    pub fn players(&self) -> BTreeSet<u8> {
        self.contributor.iter().map(|c| c.player).collect()
    }

    /// Whether a model of this provenance may take part in team `team`'s merge
    /// (with its roster, if messages are signed); why not, if not.
    pub fn trust(&self, team: u8, roster: Option<&Roster>) -> Result<(), String> {
        if self.team != team {
            return Err(format!("learned by team {}, this is team {team}", self.team));
        }
        if let Some(p) = self.contributor.iter().find(|c| self.flagged.contains(&c.player)) {
            return Err(format!(
                "learned from player {}, who was then found mirrored",
                p.player
            ));
        }
        if let Some(roster) = roster {
            for c in &self.contributor {
                let now = roster.key(c.player).map(fingerprint);
                if now.as_deref() != Some(c.key.as_str()) {
                    return Err(format!(
                        "learned from player {} with key {:?}, which the roster does not have",
                        c.player, c.key
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The provenance file beside a model file.
pub fn provenance_path(model: &Path) -> PathBuf {
    let mut name = model.as_os_str().to_os_string();
    name.push(".contributors.toml");
    PathBuf::from(name)
}

/// Reads the provenance file beside `model`.
pub fn load(model: &Path) -> Result<Provenance, String> {
    let path = provenance_path(model);
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}
