//! The room awareness's part of an SPL team message, for official games where
//! no sideline computer may talk to the robots: a fixed [`PART_BYTES`] that a
//! team's own message code puts into its (at most 128-byte) message, beside its
//! own content, and hands to the robot agent when a teammate's message comes.
//!
//! Layout (little-endian):
//!
//! | bytes | field |
//! |---|---|
//! | 0 | format, [`PART_FORMAT`] |
//! | 1 | player, 1 to 20 |
//! | 2 | flags: 1 fallen, 2 penalised, 4 a flip just made, 8 a ball, 16 the pose in doubt |
//! | 3–8 | pose: x, y in cm (i16), θ in 1/10000 rad (i16), team frame |
//! | 9, 10 | confidence in the current and in the mirrored pose, 0 to 255 |
//! | 11–14 | the ball on the field, x, y in cm (i16); 0 without one |
//! | 15 | the ball's age, 1/10 s (255: 25.5 s or older) |
//! | 16–19 | the venue model's identity ([`model_identity`]) |
//! | 20–23 | the sender's wall clock, ms (modulo 2³²) |
//! | 24–31 | MAC: keyed BLAKE3 of the team key over a context, the team number and bytes 0–23, first 8 bytes |
//!
//! [`PartSealer`] writes and authenticates; [`PartOpener`] checks the MAC, that
//! the sender's clock is within a skew of the receiver's, and that each sender's
//! parts come in the order they were made (a replayed part is refused).

use std::collections::BTreeMap;

use thiserror::Error;

use crate::{BallObservation, Pose, MAX_PLAYER};

/// The part's size, bytes (a quarter of the SPL's 128-byte limit).
pub const PART_BYTES: usize = 32;
/// The part's format.
pub const PART_FORMAT: u8 = 1;
/// Bytes the MAC covers.
const SIGNED_BYTES: usize = 24;
/// The MAC's context: a team key used for anything else gives other MACs.
const CONTEXT: &[u8] = b"spl room awareness team message part v1";

const FALLEN: u8 = 1;
const PENALISED: u8 = 2;
const FLIPPED: u8 = 4;
const BALL: u8 = 8;
const IN_DOUBT: u8 = 16;

/// What a robot tells its teammates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoomPart {
    pub player: u8,
    pub fallen: bool,
    pub penalised: bool,
    /// The robot flipped its pose since its last part.
    pub flipped: bool,
    /// The pose is in doubt (since a fall, a penalty, a reset or a flip, until
    /// the robot's room confirms it or the team finds a ball it saw since then
    /// where its teammates see it): its ball calls no teammate mirrored.
    pub in_doubt: bool,
    /// The self-localization's pose (cm and 1/10000 rad on the wire).
    pub pose: Pose,
    /// Room-awareness confidences, 0 to 1 (1/255 on the wire).
    pub confidence_current: f32,
    pub confidence_mirrored: f32,
    /// The ball on the field (team frame, metres) and its age, ms.
    pub ball: Option<([f32; 2], u32)>,
    /// The venue model the robot started with ([`model_identity`]); 0: none.
    pub venue_model: u32,
    /// The sender's wall clock, ms modulo 2³².
    pub sent_ms: u32,
}

/// Why a part was refused.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum PartError {
    #[error("a part of {found} bytes, not {PART_BYTES}")]
    WrongLength { found: usize },
    #[error("part format {found}, this build reads {PART_FORMAT}")]
    WrongFormat { found: u8 },
    #[error("player {0} outside 1 to {MAX_PLAYER}")]
    BadPlayer(u8),
    #[error("the MAC does not match: not made with this team's key")]
    Forged,
    #[error("sent {skew_ms} ms away from this robot's clock")]
    Stale { skew_ms: u32 },
    #[error("not newer than player {player}'s last part")]
    Replayed { player: u8 },
    #[error("this robot's own part")]
    Own,
}

/// A short identity of a model file's bytes: the first four bytes of its
/// BLAKE3 hash (never 0, which means "none").
pub fn model_identity(model_bytes: &[u8]) -> u32 {
    let h = blake3::hash(model_bytes);
    let b = h.as_bytes();
    u32::from_le_bytes([b[0], b[1], b[2], b[3]]).max(1)
}

fn mac(key: &[u8; 32], team: u8, signed: &[u8]) -> [u8; 8] {
    let mut h = blake3::Hasher::new_keyed(key);
    h.update(CONTEXT);
    h.update(&[team]);
    h.update(signed);
    let mut out = [0u8; 8];
    out.copy_from_slice(&h.finalize().as_bytes()[..8]);
    out
}

fn cm(v: f32) -> i16 {
    (f64::from(v) * 100.0).round().clamp(-32768.0, 32767.0) as i16
}

fn unit(v: f32) -> u8 {
    (f64::from(v).clamp(0.0, 1.0) * 255.0).round() as u8
}

/// Writes this robot's parts with its team's key.
#[derive(Clone)]
pub struct PartSealer {
    team: u8,
    key: [u8; 32],
}

impl std::fmt::Debug for PartSealer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PartSealer")
            .field("team", &self.team)
            .finish_non_exhaustive()
    }
}

impl PartSealer {
    pub fn new(team: u8, key: [u8; 32]) -> Self {
        Self { team, key }
    }

    /// The part's bytes, MAC included. Values beyond the wire's range are
    /// clamped to it (a pose beyond ±327 m, a ball older than 25.5 s).
    pub fn seal(&self, part: &RoomPart) -> [u8; PART_BYTES] {
        let mut b = [0u8; PART_BYTES];
        b[0] = PART_FORMAT;
        b[1] = part.player;
        let mut flags = 0;
        for (on, bit) in [
            (part.fallen, FALLEN),
            (part.penalised, PENALISED),
            (part.flipped, FLIPPED),
            (part.ball.is_some(), BALL),
            (part.in_doubt, IN_DOUBT),
        ] {
            if on {
                flags |= bit;
            }
        }
        b[2] = flags;
        b[3..5].copy_from_slice(&cm(part.pose.x).to_le_bytes());
        b[5..7].copy_from_slice(&cm(part.pose.y).to_le_bytes());
        let theta = (f64::from(part.pose.theta) * 1e4)
            .round()
            .clamp(-32768.0, 32767.0) as i16;
        b[7..9].copy_from_slice(&theta.to_le_bytes());
        b[9] = unit(part.confidence_current);
        b[10] = unit(part.confidence_mirrored);
        if let Some((field, age_ms)) = part.ball {
            b[11..13].copy_from_slice(&cm(field[0]).to_le_bytes());
            b[13..15].copy_from_slice(&cm(field[1]).to_le_bytes());
            b[15] = (age_ms / 100).min(255) as u8;
        }
        b[16..20].copy_from_slice(&part.venue_model.to_le_bytes());
        b[20..24].copy_from_slice(&part.sent_ms.to_le_bytes());
        let m = mac(&self.key, self.team, &b[..SIGNED_BYTES]);
        b[SIGNED_BYTES..].copy_from_slice(&m);
        b
    }
}

/// What the receiver counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PartCounters {
    pub opened: u64,
    pub malformed: u64,
    pub forged: u64,
    pub stale: u64,
    pub replayed: u64,
}

/// Checks teammates' parts: the team's key, fresh, each sender in order.
#[derive(Clone)]
pub struct PartOpener {
    team: u8,
    own_player: u8,
    key: [u8; 32],
    max_skew_ms: u32,
    last: BTreeMap<u8, u32>,
    counters: PartCounters,
}

impl std::fmt::Debug for PartOpener {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PartOpener")
            .field("team", &self.team)
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

/// `a - b` on the wrapping millisecond clock, as a signed difference.
fn wrapping_diff(a: u32, b: u32) -> i64 {
    i64::from(a.wrapping_sub(b) as i32)
}

impl PartOpener {
    pub fn new(team: u8, own_player: u8, key: [u8; 32], max_skew_ms: u32) -> Self {
        Self {
            team,
            own_player,
            key,
            max_skew_ms,
            last: BTreeMap::new(),
            counters: PartCounters::default(),
        }
    }

    pub fn counters(&self) -> PartCounters {
        self.counters
    }

    /// A teammate's part, received when this robot's wall clock read `now_ms`
    /// (modulo 2³²).
    pub fn open(&mut self, bytes: &[u8], now_ms: u32) -> Result<RoomPart, PartError> {
        let result = self.check(bytes, now_ms);
        match &result {
            Ok(_) => self.counters.opened += 1,
            Err(PartError::Forged) => self.counters.forged += 1,
            Err(PartError::Stale { .. }) => self.counters.stale += 1,
            Err(PartError::Replayed { .. }) => self.counters.replayed += 1,
            Err(PartError::Own) => {}
            Err(_) => self.counters.malformed += 1,
        }
        result
    }

    fn check(&mut self, bytes: &[u8], now_ms: u32) -> Result<RoomPart, PartError> {
        let b: &[u8; PART_BYTES] = bytes
            .try_into()
            .map_err(|_| PartError::WrongLength { found: bytes.len() })?;
        if b[0] != PART_FORMAT {
            return Err(PartError::WrongFormat { found: b[0] });
        }
        let expected = mac(&self.key, self.team, &b[..SIGNED_BYTES]);
        // Compared in constant time.
        if !bool::from(subtle::ConstantTimeEq::ct_eq(&expected[..], &b[SIGNED_BYTES..])) {
            return Err(PartError::Forged);
        }
        let player = b[1];
        if !(1..=MAX_PLAYER).contains(&player) {
            return Err(PartError::BadPlayer(player));
        }
        if player == self.own_player {
            return Err(PartError::Own);
        }
        let i16_at = |i: usize| f32::from(i16::from_le_bytes([b[i], b[i + 1]]));
        let sent_ms = u32::from_le_bytes([b[20], b[21], b[22], b[23]]);
        let skew = wrapping_diff(now_ms, sent_ms);
        if skew.unsigned_abs() > u64::from(self.max_skew_ms) {
            return Err(PartError::Stale {
                skew_ms: skew.unsigned_abs().min(u64::from(u32::MAX)) as u32,
            });
        }
        if let Some(&last) = self.last.get(&player) {
            if wrapping_diff(sent_ms, last) <= 0 {
                return Err(PartError::Replayed { player });
            }
        }
        self.last.insert(player, sent_ms);
        let flags = b[2];
        Ok(RoomPart {
            player,
            fallen: flags & FALLEN != 0,
            penalised: flags & PENALISED != 0,
            flipped: flags & FLIPPED != 0,
            in_doubt: flags & IN_DOUBT != 0,
            pose: Pose {
                x: i16_at(3) / 100.0,
                y: i16_at(5) / 100.0,
                theta: i16_at(7) / 1e4,
            },
            confidence_current: f32::from(b[9]) / 255.0,
            confidence_mirrored: f32::from(b[10]) / 255.0,
            ball: (flags & BALL != 0)
                .then(|| ([i16_at(11) / 100.0, i16_at(13) / 100.0], u32::from(b[15]) * 100)),
            venue_model: u32::from_le_bytes([b[16], b[17], b[18], b[19]]),
            sent_ms,
        })
    }
}

impl RoomPart {
    /// The ball as the cross-check takes it.
    pub fn ball_observation(&self) -> Option<BallObservation> {
        self.ball.map(|(field, age_ms)| BallObservation {
            relative: [0.0, 0.0],
            field,
            age_ms,
            confidence: 1.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const KEY: [u8; 32] = [7; 32];

    fn part() -> RoomPart {
        RoomPart {
            player: 3,
            fallen: false,
            penalised: false,
            flipped: true,
            in_doubt: true,
            pose: Pose {
                x: -2.345,
                y: 1.5,
                theta: -3.0,
            },
            confidence_current: 0.9,
            confidence_mirrored: 0.05,
            ball: Some(([2.5, -1.25], 700)),
            venue_model: 0xdead_beef,
            sent_ms: 1_000_000,
        }
    }

    #[test]
    fn a_part_is_32_bytes_and_reads_back_within_the_wires_resolution() {
        let bytes = PartSealer::new(5, KEY).seal(&part());
        assert_eq!(bytes.len(), 32);
        assert!(bytes.len() * 4 <= crate::SPL_MESSAGE_LIMIT);
        let got = PartOpener::new(5, 1, KEY, 2000).open(&bytes, 1_000_500).unwrap();
        let p = part();
        assert!((got.pose.x - p.pose.x).abs() <= 0.005);
        assert!((got.pose.y - p.pose.y).abs() <= 0.005);
        assert!((got.pose.theta - p.pose.theta).abs() <= 1e-4);
        assert!((got.confidence_current - 0.9).abs() <= 0.5 / 255.0 + 1e-6);
        let (field, age) = got.ball.unwrap();
        assert_eq!(field, [2.5, -1.25]);
        assert_eq!(age, 700);
        assert_eq!(
            (got.player, got.flipped, got.fallen, got.in_doubt),
            (3, true, false, true)
        );
        assert_eq!(got.venue_model, 0xdead_beef);
        let none = PartSealer::new(5, KEY).seal(&RoomPart {
            ball: None,
            sent_ms: 1_000_001,
            ..part()
        });
        assert_eq!(
            PartOpener::new(5, 1, KEY, 2000)
                .open(&none, 1_000_001)
                .unwrap()
                .ball,
            None
        );
    }

    #[test]
    fn a_part_with_another_key_another_team_or_one_changed_bit_is_forged() {
        let bytes = PartSealer::new(5, KEY).seal(&part());
        let now = 1_000_000;
        assert_eq!(
            PartOpener::new(5, 1, [8; 32], 2000).open(&bytes, now),
            Err(PartError::Forged)
        );
        assert_eq!(
            PartOpener::new(6, 1, KEY, 2000).open(&bytes, now),
            Err(PartError::Forged)
        );
        for bit in 8..(SIGNED_BYTES * 8) {
            let mut b = bytes;
            b[bit / 8] ^= 1 << (bit % 8);
            assert_eq!(
                PartOpener::new(5, 1, KEY, 2000).open(&b, now),
                Err(PartError::Forged),
                "bit {bit}"
            );
        }
        let mut opener = PartOpener::new(5, 1, KEY, 2000);
        assert_eq!(
            opener.open(&bytes[..31], now),
            Err(PartError::WrongLength { found: 31 })
        );
        assert_eq!(opener.counters().malformed, 1);
    }

    #[test]
    fn an_old_part_a_replayed_part_and_ones_own_part_are_refused() {
        let sealer = PartSealer::new(5, KEY);
        let bytes = sealer.seal(&part());
        let mut opener = PartOpener::new(5, 1, KEY, 2000);
        assert!(matches!(
            opener.open(&bytes, 1_003_000),
            Err(PartError::Stale { skew_ms: 3000 })
        ));
        assert!(opener.open(&bytes, 1_001_000).is_ok());
        assert_eq!(
            opener.open(&bytes, 1_001_100),
            Err(PartError::Replayed { player: 3 })
        );
        let later = sealer.seal(&RoomPart {
            sent_ms: 1_000_200,
            ..part()
        });
        assert!(opener.open(&later, 1_001_100).is_ok());
        let c = opener.counters();
        assert_eq!((c.opened, c.stale, c.replayed), (2, 1, 1));
        let mut own = PartOpener::new(5, 3, KEY, 2000);
        assert_eq!(own.open(&bytes, 1_000_000), Err(PartError::Own));
        // The clock wraps around 2^32 ms.
        let wrapped = sealer.seal(&RoomPart {
            sent_ms: u32::MAX - 100,
            ..part()
        });
        assert!(PartOpener::new(5, 1, KEY, 2000).open(&wrapped, 400).is_ok());
    }

    #[test]
    fn a_model_identity_is_never_zero_and_tells_files_apart() {
        assert_ne!(model_identity(b"a"), model_identity(b"b"));
        assert_ne!(model_identity(b""), 0);
    }
}
