//! Every Zenoh key expression of the team service, in one place.
//!
//! | key expression | publisher | content |
//! |---|---|---|
//! | `spl/team/{team}/robot/{player}/status` | robot_agent | [`crate::RobotStatus`] at the status rate |
//! | `spl/team/{team}/robot/{player}/ball` | robot_agent | [`crate::BallObservation`] when it sees the ball |
//! | `spl/team/{team}/robot/{player}/model` | robot_agent | [`crate::ModelDelta`]: tiles learned since the last delta |
//! | `spl/team/{team}/robot/{player}/command` | robot_agent | [`crate::CommandRecord`]: commands sent to the self-localization (for the log) |
//! | `spl/team/{team}/robot/{player}/input` | the robot's own software (here sim_team) | [`crate::FrameInputMsg`]: camera frame, pose, head, state |
//! | `spl/team/{team}/robot/{player}/output` | robot_agent | [`crate::FrameResult`]: what one input frame gave (lock-step simulation) |
//! | `spl/team/{team}/server/model` | team_server | [`crate::ModelDelta`] of the merged model; also a queryable answering a [`crate::ModelSnapshot`] |
//! | `spl/team/{team}/server/ball` | team_server | [`crate::TeamBall`] |
//! | `spl/team/{team}/server/crosscheck/{player}` | team_server | [`crate::Verdict`] for that robot |
//! | `spl/team/{team}/alive/{player}` | robot_agent | liveliness token while the agent runs |
//! | `spl/team/{team}/alive/server` | team_server | liveliness token while the server runs |
//!
//! `{team}` is the SPL team number (0 to 255), `{player}` the player number
//! (1 to [`crate::MAX_PLAYER`]).

use crate::MAX_PLAYER;

/// What a robot publishes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RobotTopic {
    Status,
    Ball,
    Model,
    Command,
    Input,
    Output,
}

impl RobotTopic {
    pub const ALL: [RobotTopic; 6] = [
        RobotTopic::Status,
        RobotTopic::Ball,
        RobotTopic::Model,
        RobotTopic::Command,
        RobotTopic::Input,
        RobotTopic::Output,
    ];

    pub fn name(self) -> &'static str {
        match self {
            RobotTopic::Status => "status",
            RobotTopic::Ball => "ball",
            RobotTopic::Model => "model",
            RobotTopic::Command => "command",
            RobotTopic::Input => "input",
            RobotTopic::Output => "output",
        }
    }

    fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == s)
    }
}

/// `spl/team/{team}/robot/{player}/{topic}`.
pub fn robot(team: u8, player: u8, topic: RobotTopic) -> String {
    format!("spl/team/{team}/robot/{player}/{}", topic.name())
}

/// Match mode, on the robot's own link: the agent's team-message part for the
/// robot's software to send (`…/robot/{p}/part/out`), and the parts of
/// teammates' messages the robot's software received (`…/robot/{p}/part/in`),
/// 32 bytes each ([`crate::team_part`]).
pub fn team_part_out(team: u8, player: u8) -> String {
    format!("spl/team/{team}/robot/{player}/part/out")
}

/// See [`team_part_out`].
pub fn team_part_in(team: u8, player: u8) -> String {
    format!("spl/team/{team}/robot/{player}/part/in")
}

/// Every robot's `topic` of a team: `spl/team/{team}/robot/*/{topic}`.
pub fn all_robots(team: u8, topic: RobotTopic) -> String {
    format!("spl/team/{team}/robot/*/{}", topic.name())
}

/// Every robot's `topic` of every team: `spl/team/*/robot/*/{topic}` (a
/// simulator driving several teams).
pub fn every_team(topic: RobotTopic) -> String {
    format!("spl/team/*/robot/*/{}", topic.name())
}

/// `spl/team/{team}/server/model`: merged-model deltas, and the queryable for the
/// full merged model.
pub fn server_model(team: u8) -> String {
    format!("spl/team/{team}/server/model")
}

/// `spl/team/{team}/server/ball`.
pub fn server_ball(team: u8) -> String {
    format!("spl/team/{team}/server/ball")
}

/// `spl/team/{team}/server/crosscheck/{player}`.
pub fn crosscheck(team: u8, player: u8) -> String {
    format!("spl/team/{team}/server/crosscheck/{player}")
}

/// `spl/team/{team}/alive/{player}`.
pub fn alive(team: u8, player: u8) -> String {
    format!("spl/team/{team}/alive/{player}")
}

/// `spl/team/{team}/alive/server`.
pub fn alive_server(team: u8) -> String {
    format!("spl/team/{team}/alive/server")
}

/// Every liveliness token of a team: `spl/team/{team}/alive/*`.
pub fn alive_all(team: u8) -> String {
    format!("spl/team/{team}/alive/*")
}

/// The team and player of a robot key; `None` for anything else (also for player
/// numbers out of range).
pub fn parse_robot(key: &str) -> Option<(u8, u8, RobotTopic)> {
    let mut parts = key.split('/');
    let (spl, team_word, team, robot_word, player, topic) = (
        parts.next()?,
        parts.next()?,
        parts.next()?,
        parts.next()?,
        parts.next()?,
        parts.next()?,
    );
    if parts.next().is_some() || spl != "spl" || team_word != "team" || robot_word != "robot" {
        return None;
    }
    let player: u8 = player.parse().ok()?;
    if !(1..=MAX_PLAYER).contains(&player) {
        return None;
    }
    Some((team.parse().ok()?, player, RobotTopic::parse(topic)?))
}

/// The player of a liveliness token `spl/team/{team}/alive/{player}`.
pub fn parse_alive(key: &str) -> Option<(u8, u8)> {
    let rest = key.strip_prefix("spl/team/")?;
    let (team, rest) = rest.split_once('/')?;
    let player = rest.strip_prefix("alive/")?;
    let player: u8 = player.parse().ok()?;
    (1..=MAX_PLAYER).contains(&player).then_some(())?;
    Some((team.parse().ok()?, player))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robot_keys_parse_back_to_their_parts() {
        for topic in RobotTopic::ALL {
            let k = robot(12, 3, topic);
            assert_eq!(parse_robot(&k), Some((12, 3, topic)), "{k}");
        }
        assert_eq!(robot(5, 2, RobotTopic::Status), "spl/team/5/robot/2/status");
        assert_eq!(parse_alive(&alive(7, 4)), Some((7, 4)));
    }

    #[test]
    fn foreign_or_malformed_keys_are_not_robot_keys() {
        for k in [
            "spl/team/5/robot/0/status",
            "spl/team/5/robot/21/status",
            "spl/team/5/robot/2/status/extra",
            "spl/team/x/robot/2/status",
            "spl/team/5/server/model",
            "spl/team/5/robot/2/unknown",
            "other/team/5/robot/2/status",
        ] {
            assert_eq!(parse_robot(k), None, "{k}");
        }
        assert_eq!(parse_alive(&alive_server(5)), None);
    }
}
