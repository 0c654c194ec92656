//! Between the room awareness and the team protocol: models to snapshots and
//! deltas and back, and what changed since the last delta.

use room_awareness::model::{BackgroundModel, ModelError, TileStats};
use room_awareness::tiles::{TileId, TileParams};

use crate::{Geometry, ModelDelta, ModelSnapshot, TileUpdate};

/// The protocol's form of a tile geometry.
pub fn geometry_msg(t: &TileParams) -> Geometry {
    Geometry {
        radius: t.radius as f32,
        bottom: t.bottom as f32,
        top: t.top as f32,
        rows: t.rows,
        columns: t.columns,
        walls: t.walls.map(|w| w.map(|v| v as f32)),
    }
}

/// Whether a message's geometry is this one (to float precision).
pub fn same_geometry(g: &Geometry, t: &TileParams) -> bool {
    g.rows == t.rows
        && g.columns == t.columns
        && (f64::from(g.radius) - t.radius).abs() < 1e-3
        && (f64::from(g.bottom) - t.bottom).abs() < 1e-3
        && (f64::from(g.top) - t.top).abs() < 1e-3
        && match (g.walls, t.walls) {
            (None, None) => true,
            (Some(a), Some(b)) => a.iter().zip(b).all(|(a, b)| (f64::from(*a) - b).abs() < 1e-3),
            _ => false,
        }
}

fn update_of(index: TileId, t: &TileStats) -> TileUpdate {
    TileUpdate {
        index,
        count: t.count,
        mean: t.mean,
        variance: t.variance,
    }
}

fn stats_of(u: &TileUpdate) -> TileStats {
    TileStats {
        count: u.count,
        mean: u.mean,
        variance: u.variance,
    }
}

/// Every learned tile of a model.
pub fn snapshot(model: &BackgroundModel, version: u32) -> ModelSnapshot {
    ModelSnapshot {
        geometry: geometry_msg(model.geometry()),
        version,
        carpet: model.carpet(),
        tiles: model
            .tiles()
            .iter()
            .enumerate()
            .filter(|(_, t)| t.count > 0)
            .map(|(i, t)| update_of(i as TileId, t))
            .collect(),
    }
}

/// A model from a (validated) snapshot, for the configured geometry.
pub fn model_from_snapshot(s: &ModelSnapshot, geometry: &TileParams) -> Result<BackgroundModel, ModelError> {
    if !same_geometry(&s.geometry, geometry) {
        return Err(ModelError::GeometryMismatch {
            found: format!("{:?}", s.geometry),
            expected: format!("{geometry:?}"),
        });
    }
    let mut m = BackgroundModel::new(geometry);
    m.set_carpet(s.carpet);
    apply(&mut m, &s.tiles);
    Ok(m)
}

/// Writes received tiles into a model.
pub fn apply(model: &mut BackgroundModel, tiles: &[TileUpdate]) {
    for u in tiles {
        model.set_tile(u.index, stats_of(u));
    }
}

/// Remembers what was last sent, to send only the tiles learned since.
#[derive(Clone, Debug, Default)]
pub struct DeltaTracker {
    sent_counts: Vec<u32>,
    version: u32,
}

impl DeltaTracker {
    pub fn new() -> Self {
        Self::default()
    }

    /// The tiles whose count changed since the last call, or `None` if none did.
    /// A tile the robot no longer knows (its model was replaced) goes with count
    /// 0: the receiver forgets what it had from this robot there.
    pub fn delta(&mut self, model: &BackgroundModel) -> Option<ModelDelta> {
        let tiles = model.tiles();
        self.sent_counts.resize(tiles.len(), 0);
        let mut changed = Vec::new();
        for (i, (t, sent)) in tiles.iter().zip(self.sent_counts.iter_mut()).enumerate() {
            if t.count != *sent {
                changed.push(update_of(i as TileId, t));
                *sent = t.count;
            }
        }
        if changed.is_empty() {
            return None;
        }
        self.version = self.version.wrapping_add(1);
        Some(ModelDelta {
            geometry: geometry_msg(model.geometry()),
            version: self.version,
            carpet: model.carpet(),
            tiles: changed,
        })
    }

    /// Sends everything again with the next delta (after a reconnect).
    pub fn resend_all(&mut self) {
        self.sent_counts.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BINS;

    fn model() -> BackgroundModel {
        let g = TileParams::default();
        let mut m = BackgroundModel::new(&g);
        let t = TileStats {
            count: 3,
            mean: [1.0 / BINS as f32; BINS],
            ..TileStats::default()
        };
        m.set_tile(5, t);
        m.set_carpet(Some([88.0, 106.0, 94.0]));
        m
    }

    #[test]
    fn a_tile_forgotten_by_a_replaced_model_is_sent_as_forgotten_and_passes_validation() {
        let mut tracker = DeltaTracker::new();
        let m = model();
        assert_eq!(tracker.delta(&m).map(|d| d.tiles.len()), Some(1));
        // The model is replaced by one that knows another tile only.
        let mut other = BackgroundModel::new(m.geometry());
        other.set_tile(7, *m.tile(5));
        let d = tracker.delta(&other).expect("two tiles changed");
        let counts: Vec<(u16, u32)> = d.tiles.iter().map(|t| (t.index, t.count)).collect();
        assert_eq!(counts, vec![(5, 0), (7, 3)]);
        crate::validate(&crate::Body::ModelDelta(d)).expect("a forgotten tile is valid in a delta");
        assert_eq!(tracker.delta(&other), None);
    }

    #[test]
    fn a_snapshot_round_trips_to_the_same_model() {
        let m = model();
        let s = snapshot(&m, 4);
        assert_eq!(s.tiles.len(), 1);
        crate::validate(&crate::Body::ModelSnapshot(s.clone())).unwrap();
        assert_eq!(model_from_snapshot(&s, &TileParams::default()).unwrap(), m);
        let other = TileParams {
            columns: 24,
            ..TileParams::default()
        };
        assert!(model_from_snapshot(&s, &other).is_err());
    }

    #[test]
    fn a_model_learned_on_the_walls_is_not_taken_for_one_on_the_cylinder_or_on_other_walls() {
        let walls = |w: Option<[f64; 2]>| TileParams {
            walls: w,
            ..TileParams::default()
        };
        let hall = walls(Some([9.0, 7.0]));
        let on_walls = BackgroundModel::new(&hall);
        let s = snapshot(&on_walls, 1);
        assert_eq!(s.geometry.walls, Some([9.0, 7.0]));
        crate::validate(&crate::Body::ModelSnapshot(s.clone())).expect("walls within range are valid");
        assert!(model_from_snapshot(&s, &hall).is_ok());
        assert!(model_from_snapshot(&s, &walls(None)).is_err());
        assert!(model_from_snapshot(&s, &walls(Some([9.0, 13.0]))).is_err());
        assert!(!same_geometry(&snapshot(&model(), 1).geometry, &hall));
        // Walls that are no hall are refused on the wire.
        for w in [[f32::NAN, 7.0], [9.0, 0.5], [9.0, 1e6]] {
            let mut bad = s.clone();
            bad.geometry.walls = Some(w);
            assert!(
                crate::validate(&crate::Body::ModelSnapshot(bad)).is_err(),
                "{w:?}"
            );
        }
    }

    #[test]
    fn a_delta_holds_only_what_changed_since_the_last() {
        let mut m = model();
        let mut d = DeltaTracker::new();
        let first = d.delta(&m).unwrap();
        assert_eq!(first.tiles.len(), 1);
        assert!(d.delta(&m).is_none());
        let mut t = *m.tile(9);
        t.count = 1;
        m.set_tile(9, t);
        let second = d.delta(&m).unwrap();
        assert_eq!(second.tiles.iter().map(|t| t.index).collect::<Vec<_>>(), [9]);
        assert_eq!(second.version, first.version + 1);
        d.resend_all();
        assert_eq!(d.delta(&m).unwrap().tiles.len(), 2);
    }
}
