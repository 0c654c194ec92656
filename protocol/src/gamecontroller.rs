//! The SPL GameController's packets, byte for byte (layout in
//! `../shared/reference/gamecontroller.md`, from the public GameController3
//! headers): the control data it broadcasts to the robots
//! (`RoboCupGameControlData`, version 18, 118 bytes, UDP port 3838) and the status a
//! robot returns (`RoboCupGameControlReturnData`, version 4, 32 bytes, UDP port
//! 3939). All multi-byte fields little-endian and packed. A packet of another
//! length, header or version is a typed error (the caller ignores and counts it).

use thiserror::Error;

/// UDP port the GameController broadcasts its control data to.
pub const CONTROL_PORT: u16 = 3838;
/// UDP port robots send their status to.
pub const RETURN_PORT: u16 = 3939;
pub const CONTROL_HEADER: [u8; 4] = *b"RGme";
pub const CONTROL_VERSION: u8 = 18;
pub const CONTROL_BYTES: usize = 118;
pub const RETURN_HEADER: [u8; 4] = *b"RGrt";
pub const RETURN_VERSION: u8 = 4;
pub const RETURN_BYTES: usize = 32;
/// Robots per team in a packet.
pub const MAX_NUM_PLAYERS: usize = 20;
/// Team messages a team may send in a game (`messageBudget` at the start;
/// more for extra time).
pub const MESSAGE_BUDGET: u16 = 1200;
/// A team's messages go to UDP port this + team number.
pub const TEAM_MESSAGE_BASE_PORT: u16 = 10000;
const TEAM_BYTES: usize = 50;
/// The penalty codes of `RoboCupGameControlData.h` (`PENALTY_*`).
pub const PENALTY_NONE: u8 = 0;
pub const PENALTY_SPL_ILLEGAL_BALL_CONTACT: u8 = 1;
pub const PENALTY_SPL_PLAYER_PUSHING: u8 = 2;
pub const PENALTY_SPL_ILLEGAL_MOTION_IN_SET: u8 = 3;
pub const PENALTY_SPL_INACTIVE_PLAYER: u8 = 4;
pub const PENALTY_SPL_ILLEGAL_POSITION: u8 = 5;
pub const PENALTY_SPL_LEAVING_THE_FIELD: u8 = 6;
pub const PENALTY_SPL_REQUEST_FOR_PICKUP: u8 = 7;
pub const PENALTY_SPL_LOCAL_GAME_STUCK: u8 = 8;
pub const PENALTY_SPL_ILLEGAL_POSITION_IN_SET: u8 = 9;
pub const PENALTY_SPL_PLAYER_STANCE: u8 = 10;
pub const PENALTY_SPL_ILLEGAL_MOTION_IN_STANDBY: u8 = 11;
/// Penalty code of a substitute (not on the field).
pub const PENALTY_SUBSTITUTE: u8 = 14;
pub const PENALTY_MANUAL: u8 = 15;
/// The GameController wants a robot's status at 0.5 to 2 packets a second.
pub const RETURN_INTERVAL_BOUNDS_S: [f64; 2] = [0.5, 2.0];

/// Why a packet was refused.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum GameControllerError {
    #[error("{found} bytes, expected {expected}")]
    WrongLength { found: usize, expected: usize },
    #[error("header {found:?} is not {expected:?}")]
    WrongHeader { found: [u8; 4], expected: [u8; 4] },
    #[error("version {found}, expected {expected}")]
    WrongVersion { found: u8, expected: u8 },
    #[error("invalid field: {0}")]
    Invalid(&'static str),
}

/// The game state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GameState {
    Initial,
    Ready,
    Set,
    Playing,
    Finished,
    Standby,
    /// A code this build does not know.
    Other(u8),
}

impl GameState {
    fn from_u8(v: u8) -> Self {
        match v {
            0 => Self::Initial,
            1 => Self::Ready,
            2 => Self::Set,
            3 => Self::Playing,
            4 => Self::Finished,
            5 => Self::Standby,
            v => Self::Other(v),
        }
    }

    fn to_u8(self) -> u8 {
        match self {
            Self::Initial => 0,
            Self::Ready => 1,
            Self::Set => 2,
            Self::Playing => 3,
            Self::Finished => 4,
            Self::Standby => 5,
            Self::Other(v) => v,
        }
    }
}

/// One robot's entry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RobotInfo {
    /// 0: none; 1..=11 game penalties; 14 substitute; 15 manual.
    pub penalty: u8,
    pub secs_till_unpenalised: u8,
}

/// One team's entry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TeamInfo {
    pub team_number: u8,
    pub field_player_colour: u8,
    pub goalkeeper_colour: u8,
    pub goalkeeper: u8,
    pub score: u8,
    pub penalty_shot: u8,
    pub single_shots: u16,
    pub message_budget: u16,
    pub players: [RobotInfo; MAX_NUM_PLAYERS],
}

/// `RoboCupGameControlData`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ControlData {
    pub packet_number: u8,
    pub players_per_team: u8,
    pub competition_phase: u8,
    pub competition_type: u8,
    pub game_phase: u8,
    pub state: GameState,
    pub set_play: u8,
    pub first_half: u8,
    /// 255: none.
    pub kicking_team: u8,
    pub secs_remaining: i16,
    pub secondary_time: i16,
    pub teams: [TeamInfo; 2],
}

fn check(bytes: &[u8], expected: usize, header: [u8; 4], version: u8) -> Result<(), GameControllerError> {
    if bytes.len() != expected {
        return Err(GameControllerError::WrongLength {
            found: bytes.len(),
            expected,
        });
    }
    let found = [bytes[0], bytes[1], bytes[2], bytes[3]];
    if found != header {
        return Err(GameControllerError::WrongHeader {
            found,
            expected: header,
        });
    }
    if bytes[4] != version {
        return Err(GameControllerError::WrongVersion {
            found: bytes[4],
            expected: version,
        });
    }
    Ok(())
}

impl ControlData {
    /// The control data of a game being played between `teams` (team numbers;
    /// the first kicks off): five players a team, ten minutes left of the second
    /// half, the full message budget, no penalties. Change the fields a case needs.
    pub fn playing(teams: [u8; 2]) -> Self {
        let info = |team_number| TeamInfo {
            team_number,
            message_budget: MESSAGE_BUDGET,
            ..TeamInfo::default()
        };
        Self {
            packet_number: 0,
            players_per_team: 5,
            competition_phase: 0,
            competition_type: 0,
            game_phase: 0,
            state: GameState::Playing,
            set_play: 0,
            first_half: 0,
            kicking_team: teams[0],
            secs_remaining: 600,
            secondary_time: 0,
            teams: [info(teams[0]), info(teams[1])],
        }
    }

    /// Decodes a control packet.
    pub fn parse(bytes: &[u8]) -> Result<Self, GameControllerError> {
        check(bytes, CONTROL_BYTES, CONTROL_HEADER, CONTROL_VERSION)?;
        let u16_at = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
        let team = |base: usize| {
            let mut players = [RobotInfo::default(); MAX_NUM_PLAYERS];
            for (k, p) in players.iter_mut().enumerate() {
                let at = base + 10 + 2 * k;
                *p = RobotInfo {
                    penalty: bytes[at],
                    secs_till_unpenalised: bytes[at + 1],
                };
            }
            TeamInfo {
                team_number: bytes[base],
                field_player_colour: bytes[base + 1],
                goalkeeper_colour: bytes[base + 2],
                goalkeeper: bytes[base + 3],
                score: bytes[base + 4],
                penalty_shot: bytes[base + 5],
                single_shots: u16_at(base + 6),
                message_budget: u16_at(base + 8),
                players,
            }
        };
        Ok(Self {
            packet_number: bytes[5],
            players_per_team: bytes[6],
            competition_phase: bytes[7],
            competition_type: bytes[8],
            game_phase: bytes[9],
            state: GameState::from_u8(bytes[10]),
            set_play: bytes[11],
            first_half: bytes[12],
            kicking_team: bytes[13],
            secs_remaining: u16_at(14) as i16,
            secondary_time: u16_at(16) as i16,
            teams: [team(18), team(18 + TEAM_BYTES)],
        })
    }

    /// Encodes it as the GameController does.
    pub fn to_bytes(&self) -> [u8; CONTROL_BYTES] {
        let mut b = [0u8; CONTROL_BYTES];
        b[..4].copy_from_slice(&CONTROL_HEADER);
        b[4] = CONTROL_VERSION;
        b[5] = self.packet_number;
        b[6] = self.players_per_team;
        b[7] = self.competition_phase;
        b[8] = self.competition_type;
        b[9] = self.game_phase;
        b[10] = self.state.to_u8();
        b[11] = self.set_play;
        b[12] = self.first_half;
        b[13] = self.kicking_team;
        b[14..16].copy_from_slice(&self.secs_remaining.to_le_bytes());
        b[16..18].copy_from_slice(&self.secondary_time.to_le_bytes());
        for (t, team) in self.teams.iter().enumerate() {
            let base = 18 + t * TEAM_BYTES;
            b[base] = team.team_number;
            b[base + 1] = team.field_player_colour;
            b[base + 2] = team.goalkeeper_colour;
            b[base + 3] = team.goalkeeper;
            b[base + 4] = team.score;
            b[base + 5] = team.penalty_shot;
            b[base + 6..base + 8].copy_from_slice(&team.single_shots.to_le_bytes());
            b[base + 8..base + 10].copy_from_slice(&team.message_budget.to_le_bytes());
            for (k, p) in team.players.iter().enumerate() {
                b[base + 10 + 2 * k] = p.penalty;
                b[base + 11 + 2 * k] = p.secs_till_unpenalised;
            }
        }
        b
    }

    /// The entry of a team by its number.
    pub fn team(&self, team_number: u8) -> Option<&TeamInfo> {
        self.teams.iter().find(|t| t.team_number == team_number)
    }

    /// The penalty of a robot (player 1-based); `None` if its team or number is
    /// not in the packet.
    pub fn penalty(&self, team_number: u8, player: u8) -> Option<u8> {
        let i = usize::from(player).checked_sub(1)?;
        Some(self.team(team_number)?.players.get(i)?.penalty)
    }
}

/// `RoboCupGameControlReturnData`: a robot's status for the GameController.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReturnData {
    /// 1-based.
    pub player: u8,
    pub team: u8,
    pub fallen: bool,
    /// x and y in millimetres, theta in radians (+x towards the opponent goal).
    pub pose: [f32; 3],
    /// Seconds since the ball was seen; −1: never.
    pub ball_age: f32,
    /// Relative to the robot, millimetres.
    pub ball: [f32; 2],
}

impl ReturnData {
    pub fn to_bytes(&self) -> [u8; RETURN_BYTES] {
        let mut b = [0u8; RETURN_BYTES];
        b[..4].copy_from_slice(&RETURN_HEADER);
        b[4] = RETURN_VERSION;
        b[5] = self.player;
        b[6] = self.team;
        b[7] = u8::from(self.fallen);
        let floats = [
            self.pose[0],
            self.pose[1],
            self.pose[2],
            self.ball_age,
            self.ball[0],
            self.ball[1],
        ];
        for (k, f) in floats.iter().enumerate() {
            b[8 + 4 * k..12 + 4 * k].copy_from_slice(&f.to_le_bytes());
        }
        b
    }

    /// Decodes a status packet as the GameController checks it: length, header,
    /// version, a player number from 1 to 20, `fallen` 0 or 1, no NaN.
    pub fn parse(bytes: &[u8]) -> Result<Self, GameControllerError> {
        check(bytes, RETURN_BYTES, RETURN_HEADER, RETURN_VERSION)?;
        if !(1..=MAX_NUM_PLAYERS).contains(&usize::from(bytes[5])) {
            return Err(GameControllerError::Invalid("player must be 1 to 20"));
        }
        if bytes[7] > 1 {
            return Err(GameControllerError::Invalid("fallen must be 0 or 1"));
        }
        let f = |k: usize| {
            f32::from_le_bytes([
                bytes[8 + 4 * k],
                bytes[9 + 4 * k],
                bytes[10 + 4 * k],
                bytes[11 + 4 * k],
            ])
        };
        let floats: Vec<f32> = (0..6).map(f).collect();
        if floats.iter().any(|v| v.is_nan()) {
            return Err(GameControllerError::Invalid("NaN"));
        }
        Ok(Self {
            player: bytes[5],
            team: bytes[6],
            fallen: bytes[7] == 1,
            pose: [floats[0], floats[1], floats[2]],
            ball_age: floats[3],
            ball: [floats[4], floats[5]],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A control packet written by hand at the reference's offsets.
    fn handmade() -> Vec<u8> {
        let mut b = vec![0u8; 118];
        b[..4].copy_from_slice(b"RGme");
        b[4] = 18;
        b[5] = 77; // packetNumber
        b[6] = 7; // playersPerTeam
        b[10] = 3; // PLAYING
        b[12] = 1; // firstHalf
        b[13] = 5; // kickingTeam
        b[14..16].copy_from_slice(&(-12i16).to_le_bytes());
        b[16..18].copy_from_slice(&300i16.to_le_bytes());
        // Team 0 at 18: number 5, score 2, messageBudget 1160 at offset 8.
        b[18] = 5;
        b[22] = 2;
        b[26..28].copy_from_slice(&1160u16.to_le_bytes());
        // Player 3 of team 5 penalised (code 5) for 30 more seconds: 18 + 10 + 2*2.
        b[32] = 5;
        b[33] = 30;
        // Team 1 at 68: number 9, player 1 a substitute.
        b[68] = 9;
        b[78] = PENALTY_SUBSTITUTE;
        b
    }

    #[test]
    fn a_control_packet_is_read_at_the_reference_offsets() {
        let d = ControlData::parse(&handmade()).expect("valid");
        assert_eq!(d.packet_number, 77);
        assert_eq!(d.players_per_team, 7);
        assert_eq!(d.state, GameState::Playing);
        assert_eq!(d.first_half, 1);
        assert_eq!(d.kicking_team, 5);
        assert_eq!(d.secs_remaining, -12);
        assert_eq!(d.secondary_time, 300);
        let t = d.team(5).expect("team 5");
        assert_eq!((t.score, t.message_budget), (2, 1160));
        assert_eq!(d.penalty(5, 3), Some(5));
        assert_eq!(t.players[2].secs_till_unpenalised, 30);
        assert_eq!(d.penalty(5, 1), Some(0));
        assert_eq!(d.penalty(9, 1), Some(PENALTY_SUBSTITUTE));
        assert_eq!(d.penalty(6, 1), None);
        assert_eq!(d.penalty(5, 0), None);
        assert_eq!(d.penalty(5, 21), None);
    }

    #[test]
    fn a_control_packet_encodes_byte_for_byte_as_it_was_read() {
        let bytes = handmade();
        let d = ControlData::parse(&bytes).expect("valid");
        assert_eq!(d.to_bytes().to_vec(), bytes);
    }

    #[test]
    fn packets_of_another_length_header_or_version_are_refused() {
        let good = handmade();
        assert_eq!(
            ControlData::parse(&good[..117]),
            Err(GameControllerError::WrongLength {
                found: 117,
                expected: 118
            })
        );
        let mut bad = good.clone();
        bad[0] = b'X';
        assert!(matches!(
            ControlData::parse(&bad),
            Err(GameControllerError::WrongHeader { .. })
        ));
        let mut old = good;
        old[4] = 17;
        assert_eq!(
            ControlData::parse(&old),
            Err(GameControllerError::WrongVersion {
                found: 17,
                expected: 18
            })
        );
    }

    #[test]
    fn a_status_packet_has_the_reference_layout_and_the_controllers_checks() {
        let r = ReturnData {
            player: 2,
            team: 5,
            fallen: true,
            pose: [-3200.0, 1500.0, 0.5],
            ball_age: -1.0,
            ball: [800.0, -200.0],
        };
        let b = r.to_bytes();
        assert_eq!(b.len(), 32);
        assert_eq!(&b[..4], b"RGrt");
        assert_eq!((b[4], b[5], b[6], b[7]), (4, 2, 5, 1));
        assert_eq!(f32::from_le_bytes([b[8], b[9], b[10], b[11]]), -3200.0);
        assert_eq!(f32::from_le_bytes([b[20], b[21], b[22], b[23]]), -1.0);
        assert_eq!(f32::from_le_bytes([b[28], b[29], b[30], b[31]]), -200.0);
        assert_eq!(ReturnData::parse(&b), Ok(r));
        let mut nan = b;
        nan[12..16].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(ReturnData::parse(&nan), Err(GameControllerError::Invalid("NaN")));
        let mut fallen = b;
        fallen[7] = 2;
        assert!(ReturnData::parse(&fallen).is_err());
        // Players 1 to 20, as GameController3 takes them.
        for (player, ok) in [(0u8, false), (1, true), (20, true), (21, false), (255, false)] {
            let mut p = b;
            p[5] = player;
            assert_eq!(ReturnData::parse(&p).is_ok(), ok, "player {player}");
        }
    }

    #[test]
    fn the_penalty_codes_are_the_official_headers() {
        let header = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../shared/reference/RoboCupGameControlData.h");
        let Ok(text) = std::fs::read_to_string(&header) else {
            eprintln!("skipped: {} is missing", header.display());
            return;
        };
        let value = |name: &str| -> Option<u8> {
            text.lines().find_map(|l| {
                let mut w = l.split_whitespace();
                (w.next() == Some("#define") && w.next() == Some(name))
                    .then(|| w.next().and_then(|v| v.parse().ok()))
                    .flatten()
            })
        };
        for (name, code) in [
            ("PENALTY_NONE", PENALTY_NONE),
            (
                "PENALTY_SPL_ILLEGAL_BALL_CONTACT",
                PENALTY_SPL_ILLEGAL_BALL_CONTACT,
            ),
            ("PENALTY_SPL_PLAYER_PUSHING", PENALTY_SPL_PLAYER_PUSHING),
            (
                "PENALTY_SPL_ILLEGAL_MOTION_IN_SET",
                PENALTY_SPL_ILLEGAL_MOTION_IN_SET,
            ),
            ("PENALTY_SPL_INACTIVE_PLAYER", PENALTY_SPL_INACTIVE_PLAYER),
            ("PENALTY_SPL_ILLEGAL_POSITION", PENALTY_SPL_ILLEGAL_POSITION),
            ("PENALTY_SPL_LEAVING_THE_FIELD", PENALTY_SPL_LEAVING_THE_FIELD),
            ("PENALTY_SPL_REQUEST_FOR_PICKUP", PENALTY_SPL_REQUEST_FOR_PICKUP),
            ("PENALTY_SPL_LOCAL_GAME_STUCK", PENALTY_SPL_LOCAL_GAME_STUCK),
            (
                "PENALTY_SPL_ILLEGAL_POSITION_IN_SET",
                PENALTY_SPL_ILLEGAL_POSITION_IN_SET,
            ),
            ("PENALTY_SPL_PLAYER_STANCE", PENALTY_SPL_PLAYER_STANCE),
            (
                "PENALTY_SPL_ILLEGAL_MOTION_IN_STANDBY",
                PENALTY_SPL_ILLEGAL_MOTION_IN_STANDBY,
            ),
            ("PENALTY_SUBSTITUTE", PENALTY_SUBSTITUTE),
            ("PENALTY_MANUAL", PENALTY_MANUAL),
        ] {
            assert_eq!(value(name), Some(code), "{name}");
        }
    }

    #[test]
    fn the_packet_decoders_return_a_value_or_an_error_for_any_bytes() {
        crate::testkit::fuzz(
            "gamecontroller control packet",
            crate::testkit::mutations(handmade(), 256),
            |bytes| {
                if let Ok(d) = ControlData::parse(&bytes) {
                    proptest::prop_assert_eq!(d.to_bytes().to_vec(), bytes);
                }
                Ok(())
            },
        );
        let status = ReturnData {
            player: 1,
            team: 1,
            fallen: false,
            pose: [0.0; 3],
            ball_age: 1.0,
            ball: [0.0; 2],
        }
        .to_bytes()
        .to_vec();
        crate::testkit::fuzz(
            "gamecontroller status packet",
            crate::testkit::mutations(status, 64),
            |bytes| {
                let _ = ReturnData::parse(&bytes);
                Ok(())
            },
        );
    }
}
