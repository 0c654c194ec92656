//! The background model: per tile, the moving mean and variance of every bin
//! (the paper's equations 1 and 2), saved and loaded with a versioned format.

#[cfg(feature = "files")]
use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::histogram::{Histogram, Percept, BINS};
use crate::tiles::{TileId, TileParams};

/// Background-model parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelParams {
    /// The paper's N: the weight of the old mean against one new perception. The
    /// first perception of a tile is copied.
    pub n: f32,
    /// Weigh the old mean by `min(count, n)` instead of `n`, so that the first
    /// `n` perceptions are averaged exactly (this project's; the paper uses a
    /// fixed `n` after the first copy, under which the first perception keeps a
    /// weight of `n / (n + 1)` after the second).
    pub ramp_up: bool,
}

impl Default for ModelParams {
    fn default() -> Self {
        Self {
            n: 50.0,
            ramp_up: true,
        }
    }
}

/// What the model knows about one tile.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TileStats {
    /// Number of perceptions learned (saturates at `u32::MAX`).
    pub count: u32,
    pub mean: Histogram,
    pub variance: Histogram,
}

impl Default for TileStats {
    fn default() -> Self {
        Self {
            count: 0,
            mean: [0.0; BINS],
            variance: [0.0; BINS],
        }
    }
}

impl TileStats {
    /// The paper's moving-average update, equations (1) and (2), with weight `n`
    /// for the old values: `min(count, n_max)` with `ramp_up`, else `n_max`; the
    /// first perception is copied either way.
    pub fn update(&mut self, x: &Histogram, n_max: f32, ramp_up: bool) {
        let n = match (self.count, ramp_up) {
            (0, _) => 0.0,
            (c, true) => (c as f32).min(n_max),
            (_, false) => n_max,
        };
        let k = 1.0 / (n + 1.0);
        for b in 0..BINS {
            let d = self.mean[b] - x[b];
            self.variance[b] = k * (n * self.variance[b] + n * k * d * d);
            self.mean[b] = k * (n * self.mean[b] + x[b]);
        }
        self.count = self.count.saturating_add(1);
    }
}

/// Why a model could not be loaded or used.
#[derive(Debug, Error)]
pub enum ModelError {
    #[error("not a background model (bad magic)")]
    BadMagic,
    #[error("background model format version {found} is not supported (this build reads {supported})")]
    UnsupportedVersion { found: u16, supported: u16 },
    #[error("background model is corrupt: {0}")]
    Corrupt(String),
    #[error("background model geometry {found} does not match the configured tiles {expected}")]
    GeometryMismatch { found: String, expected: String },
    #[error("{path}: {source}")]
    File {
        path: String,
        #[source]
        source: Box<ModelError>,
    },
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// Magic bytes at the start of a model file.
pub const MODEL_MAGIC: [u8; 4] = *b"RAWM";
/// The model file format this build writes and reads.
pub const MODEL_FORMAT_VERSION: u16 = 3;
/// Largest model file accepted, bytes.
pub const MAX_MODEL_BYTES: usize = 4 << 20;

/// The learned background.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BackgroundModel {
    geometry: TileParams,
    tiles: Vec<TileStats>,
    /// The carpet's colour (Y, Cb, Cr) under the lighting the model was learned
    /// in: the reference of the photometric normalisation.
    carpet: Option<[f32; 3]>,
}

impl BackgroundModel {
    /// An empty model for the given (validated) tile geometry.
    pub fn new(geometry: &TileParams) -> Self {
        Self {
            geometry: geometry.clone(),
            tiles: vec![TileStats::default(); geometry.count()],
            carpet: None,
        }
    }

    pub fn geometry(&self) -> &TileParams {
        &self.geometry
    }

    pub fn tiles(&self) -> &[TileStats] {
        &self.tiles
    }

    pub fn tile(&self, id: TileId) -> &TileStats {
        &self.tiles[usize::from(id)]
    }

    /// The carpet colour the model was learned under, if known.
    pub fn carpet(&self) -> Option<[f32; 3]> {
        self.carpet
    }

    /// Sets the carpet colour the model is learned under.
    pub fn set_carpet(&mut self, carpet: Option<[f32; 3]>) {
        self.carpet = carpet;
    }

    /// Replaces one tile's statistics (a merged or received model); an index out
    /// of range is ignored.
    pub fn set_tile(&mut self, id: TileId, stats: TileStats) {
        if let Some(t) = self.tiles.get_mut(usize::from(id)) {
            *t = stats;
        }
    }

    /// Number of tiles learned at least once.
    pub fn known_tiles(&self) -> usize {
        self.tiles.iter().filter(|t| t.count > 0).count()
    }

    /// Learns the perceived histograms.
    pub fn update(&mut self, percepts: &[Percept], params: &ModelParams) {
        for p in percepts {
            if let Some(t) = self.tiles.get_mut(usize::from(p.tile)) {
                t.update(&p.histogram, params.n, params.ramp_up);
            }
        }
    }

    /// Refuses a model learned with another tile geometry.
    pub fn check_geometry(&self, expected: &TileParams) -> Result<(), ModelError> {
        if &self.geometry != expected {
            return Err(ModelError::GeometryMismatch {
                found: format!("{:?}", self.geometry),
                expected: format!("{expected:?}"),
            });
        }
        Ok(())
    }

    /// Encodes as magic, format version (little-endian u16) and a bincode body.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(16 + self.tiles.len() * (8 * BINS + 4));
        out.extend_from_slice(&MODEL_MAGIC);
        out.extend_from_slice(&MODEL_FORMAT_VERSION.to_le_bytes());
        // Encoding a plain struct into a Vec cannot fail.
        if let Ok(body) = bincode::serde::encode_to_vec(self, bincode::config::standard()) {
            out.extend_from_slice(&body);
        }
        out
    }

    /// Decodes and validates what [`to_bytes`](Self::to_bytes) wrote.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        if bytes.len() < 6 || bytes[..4] != MODEL_MAGIC {
            return Err(ModelError::BadMagic);
        }
        let version = u16::from_le_bytes([bytes[4], bytes[5]]);
        if version != MODEL_FORMAT_VERSION {
            return Err(ModelError::UnsupportedVersion {
                found: version,
                supported: MODEL_FORMAT_VERSION,
            });
        }
        if bytes.len() > MAX_MODEL_BYTES {
            return Err(ModelError::Corrupt(format!(
                "{} bytes exceed the limit of {MAX_MODEL_BYTES}",
                bytes.len()
            )));
        }
        let config = bincode::config::standard().with_limit::<MAX_MODEL_BYTES>();
        let (model, used): (Self, usize) = bincode::serde::decode_from_slice(&bytes[6..], config)
            .map_err(|e| ModelError::Corrupt(e.to_string()))?;
        if used != bytes.len() - 6 {
            return Err(ModelError::Corrupt(format!(
                "{} trailing bytes",
                bytes.len() - 6 - used
            )));
        }
        model.validate()?;
        Ok(model)
    }

    fn validate(&self) -> Result<(), ModelError> {
        self.geometry
            .validate()
            .map_err(|e| ModelError::Corrupt(e.to_string()))?;
        if self.tiles.len() != self.geometry.count() {
            return Err(ModelError::Corrupt(format!(
                "{} tiles for a geometry of {}",
                self.tiles.len(),
                self.geometry.count()
            )));
        }
        for (i, t) in self.tiles.iter().enumerate() {
            let ok = t
                .mean
                .iter()
                .all(|m| m.is_finite() && (0.0..=1.0 + 1e-4).contains(m))
                && t.variance
                    .iter()
                    .all(|v| v.is_finite() && (0.0..=1.0).contains(v));
            if !ok {
                return Err(ModelError::Corrupt(format!(
                    "tile {i} holds values outside [0, 1]"
                )));
            }
        }
        if let Some(c) = self.carpet {
            if !c.iter().all(|v| v.is_finite() && (0.0..=255.0).contains(v)) {
                return Err(ModelError::Corrupt(format!(
                    "carpet colour {c:?} outside 0..=255"
                )));
            }
        }
        Ok(())
    }

    /// Writes the model to a file atomically (a temporary file, then a rename), so a
    /// crash never leaves a half-written model.
    #[cfg(feature = "files")]
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let io = |source| ModelError::Io {
            path: path.display().to_string(),
            source,
        };
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, self.to_bytes()).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Reads a model file; the error names the file.
    #[cfg(feature = "files")]
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let name = path.display().to_string();
        let meta = std::fs::metadata(path).map_err(|source| ModelError::Io {
            path: name.clone(),
            source,
        })?;
        if meta.len() > MAX_MODEL_BYTES as u64 {
            return Err(ModelError::File {
                path: name,
                source: Box::new(ModelError::Corrupt(format!(
                    "{} bytes exceed the limit",
                    meta.len()
                ))),
            });
        }
        let bytes = std::fs::read(path).map_err(|source| ModelError::Io {
            path: name.clone(),
            source,
        })?;
        Self::from_bytes(&bytes).map_err(|e| ModelError::File {
            path: name,
            source: Box::new(e),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn percept(tile: TileId, h: Histogram) -> Percept {
        Percept {
            tile,
            histogram: h,
            pixels: 1000,
            view_angle: 0.0,
        }
    }

    fn one_hot(b: usize) -> Histogram {
        let mut h = [0.0; BINS];
        h[b] = 1.0;
        h
    }

    #[test]
    fn the_first_perception_of_a_tile_is_copied() {
        let mut m = BackgroundModel::new(&TileParams::default());
        m.update(&[percept(3, one_hot(4))], &ModelParams::default());
        assert_eq!(m.tile(3).mean, one_hot(4));
        assert_eq!(m.tile(3).variance, [0.0; BINS]);
        assert_eq!(m.tile(3).count, 1);
        assert_eq!(m.known_tiles(), 1);
    }

    #[test]
    fn two_perceptions_give_their_mean_and_population_variance() {
        let mut m = BackgroundModel::new(&TileParams::default());
        let p = ModelParams::default();
        m.update(&[percept(0, one_hot(0))], &p);
        m.update(&[percept(0, one_hot(1))], &p);
        assert_relative_eq!(m.tile(0).mean[0], 0.5);
        assert_relative_eq!(m.tile(0).variance[0], 0.25);
    }

    #[test]
    fn with_n_fixed_the_model_forgets_old_perceptions() {
        let mut m = BackgroundModel::new(&TileParams::default());
        let p = ModelParams {
            n: 4.0,
            ramp_up: true,
        };
        for _ in 0..10 {
            m.update(&[percept(0, one_hot(0))], &p);
        }
        for _ in 0..40 {
            m.update(&[percept(0, one_hot(5))], &p);
        }
        assert!(m.tile(0).mean[5] > 0.99);
    }

    #[test]
    fn with_a_fixed_n_the_first_perception_is_copied_and_then_weighs_n_to_one() {
        let mut m = BackgroundModel::new(&TileParams::default());
        let p = ModelParams {
            n: 4.0,
            ramp_up: false,
        };
        m.update(&[percept(0, one_hot(0))], &p);
        assert_relative_eq!(m.tile(0).mean[0], 1.0);
        m.update(&[percept(0, one_hot(1))], &p);
        // Equation (1) with N = 4: (4 * 1 + 0) / 5.
        assert_relative_eq!(m.tile(0).mean[0], 0.8);
        assert_relative_eq!(m.tile(0).mean[1], 0.2);
        // Equation (2): (4 * 0 + 4/5 * 1) / 5.
        assert_relative_eq!(m.tile(0).variance[0], 0.16);
    }

    #[test]
    fn a_saved_model_loads_back_unchanged() {
        let mut m = BackgroundModel::new(&TileParams::default());
        m.update(
            &[percept(7, one_hot(2)), percept(8, one_hot(9))],
            &ModelParams::default(),
        );
        let back = BackgroundModel::from_bytes(&m.to_bytes()).unwrap();
        assert_eq!(back, m);
        let dir = std::env::temp_dir().join(format!("ra-model-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("venue.model");
        m.save(&path).unwrap();
        assert_eq!(BackgroundModel::load(&path).unwrap(), m);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_bad_model_file_is_a_clear_error() {
        let m = BackgroundModel::new(&TileParams::default());
        let bytes = m.to_bytes();
        assert!(matches!(
            BackgroundModel::from_bytes(b"nope"),
            Err(ModelError::BadMagic)
        ));
        let mut v2 = bytes.clone();
        v2[4] = 9;
        assert!(matches!(
            BackgroundModel::from_bytes(&v2),
            Err(ModelError::UnsupportedVersion { found: 9, .. })
        ));
        assert!(matches!(
            BackgroundModel::from_bytes(&bytes[..bytes.len() / 2]),
            Err(ModelError::Corrupt(_))
        ));
        let dir = std::env::temp_dir().join(format!("ra-model-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("broken.model");
        std::fs::write(&path, &bytes[..20]).unwrap();
        let err = BackgroundModel::load(&path).unwrap_err().to_string();
        assert!(err.contains("broken.model"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_model_of_another_geometry_is_refused() {
        let m = BackgroundModel::new(&TileParams::default());
        let other = TileParams {
            columns: 24,
            ..TileParams::default()
        };
        assert!(m.check_geometry(&other).is_err());
        assert!(m.check_geometry(&TileParams::default()).is_ok());
    }
}
