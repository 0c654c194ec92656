//! Who is in the game, by the GameController: a robot of the roster votes only
//! while the GameController's control data lists it as playing (any state but
//! substitute), when the server hears the GameController; without control data
//! for [`FRESH`] every robot of the roster counts. The control data is
//! unauthenticated UDP: it can only take voters away, never add one.

use std::collections::BTreeSet;
use std::time::Duration;

use protocol::gamecontroller::{ControlData, MAX_NUM_PLAYERS, PENALTY_SUBSTITUTE};

/// How long control data counts.
pub const FRESH: Duration = Duration::from_secs(5);

/// The players the GameController last listed for this team.
#[derive(Clone, Debug, Default)]
pub struct Playing {
    players: BTreeSet<u8>,
    /// When (server time, ms) the last control data of this team came.
    heard_at_ms: Option<u64>,
}

impl Playing {
    /// Takes a control packet at `now_ms`; `false` if it names no such team.
    pub fn control(&mut self, team: u8, data: &ControlData, now_ms: u64) -> bool {
        let Some(info) = data.team(team) else {
            return false;
        };
        self.players = (1..=MAX_NUM_PLAYERS as u8)
            .filter(|p| info.players[usize::from(*p) - 1].penalty != PENALTY_SUBSTITUTE)
            .collect();
        self.heard_at_ms = Some(now_ms);
        true
    }

    /// Whether `player` counts at `now_ms`.
    pub fn allows(&self, player: u8, now_ms: u64) -> bool {
        match self.heard_at_ms {
            Some(t) if now_ms.saturating_sub(t) <= FRESH.as_millis() as u64 => self.players.contains(&player),
            _ => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(team: u8, substitutes: &[u8]) -> ControlData {
        let mut data = ControlData::playing([team, 99]);
        for p in substitutes {
            data.teams[0].players[usize::from(*p) - 1].penalty = PENALTY_SUBSTITUTE;
        }
        data
    }

    #[test]
    fn a_substitute_does_not_vote_while_the_gamecontroller_is_heard_and_everyone_does_without_it() {
        let mut p = Playing::default();
        assert!(p.allows(7, 0), "without control data every robot counts");
        assert!(!p.control(6, &data(5, &[]), 0), "another game's packet");
        assert!(p.control(5, &data(5, &[7, 8]), 1000));
        assert!(p.allows(1, 1000));
        assert!(!p.allows(7, 1000));
        assert!(!p.allows(7, 1000 + FRESH.as_millis() as u64));
        assert!(
            p.allows(7, 1001 + FRESH.as_millis() as u64),
            "stale control data counts no more"
        );
    }
}
