//! All parameters of the room awareness, one typed struct per stage, loaded from
//! TOML. Every field has a default; unknown fields are refused, so a typo in a
//! config file is an error instead of a silently ignored setting.

#[cfg(feature = "files")]
use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::camera::CameraParams;
use crate::confidence::ConfidenceParams;
use crate::controller::ControllerParams;
use crate::filter::FilterParams;
use crate::gaze::GazeParams;
use crate::histogram::HistogramParams;
use crate::matching::MatchParams;
use crate::model::ModelParams;
use crate::photometric::PhotometricParams;
use crate::tiles::TileParams;

/// Why parameters were refused.
#[derive(Debug, Error)]
pub enum ParamError {
    #[error("invalid parameter: {0}")]
    Invalid(String),
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// The shipped default configuration (`room_awareness/config/default.toml`).
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../config/default.toml");

/// The room awareness as published (`room_awareness/config/paper.toml`): the
/// baseline this project is measured against.
pub const PAPER_CONFIG_TOML: &str = include_str!("../config/paper.toml");

/// `layer`'s fields over `into`'s, tables merged field by field.
fn merge_tables(into: &mut toml::Table, layer: toml::Table) {
    for (key, value) in layer {
        match (into.get_mut(&key), value) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(more)) => merge_tables(inner, more),
            (_, value) => {
                into.insert(key, value);
            }
        }
    }
}

/// Parameters of every stage.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoomAwarenessParams {
    pub camera: CameraParams,
    pub tiles: TileParams,
    pub histogram: HistogramParams,
    pub photometric: PhotometricParams,
    pub model: ModelParams,
    pub matching: MatchParams,
    pub filter: FilterParams,
    pub confidence: ConfidenceParams,
    pub controller: ControllerParams,
    pub gaze: GazeParams,
}

impl RoomAwarenessParams {
    /// Parses and validates TOML text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ParamError> {
        let params: Self = toml::from_str(text).map_err(|e| ParamError::Parse {
            path: origin.to_string(),
            message: e.to_string(),
        })?;
        params.validate()?;
        Ok(params)
    }

    /// Layered configuration: `base`, then each layer's tables and fields over
    /// it in order (e.g. the venue's file, then the robot's), field by field; a
    /// layer names what it changes and nothing else. Each layer is checked on
    /// its own first, so an unknown field or a wrong type names its file; the
    /// result is validated as a whole.
    pub fn layered(base: &Self, layers: &[(&str, &str)]) -> Result<Self, ParamError> {
        let parse = |text: &str, origin: &str| -> Result<toml::Table, ParamError> {
            let table: toml::Table = toml::from_str(text).map_err(|e| ParamError::Parse {
                path: origin.to_string(),
                message: e.to_string(),
            })?;
            // Alone over the defaults: unknown fields and wrong types, named.
            let _: Self = toml::Value::Table(table.clone())
                .try_into()
                .map_err(|e: toml::de::Error| ParamError::Parse {
                    path: origin.to_string(),
                    message: e.to_string(),
                })?;
            Ok(table)
        };
        let mut merged = toml::Table::try_from(base).map_err(|e| ParamError::Invalid(e.to_string()))?;
        for (text, origin) in layers {
            merge_tables(&mut merged, parse(text, origin)?);
        }
        let params: Self = toml::Value::Table(merged)
            .try_into()
            .map_err(|e: toml::de::Error| ParamError::Invalid(e.to_string()))?;
        params.validate().map_err(|e| match e {
            ParamError::Invalid(message) => {
                let origins: Vec<&str> = layers.iter().map(|(_, o)| *o).collect();
                ParamError::Invalid(format!("{message} (from {})", origins.join(" over ")))
            }
            other => other,
        })?;
        Ok(params)
    }

    /// [`RoomAwarenessParams::layered`] over the defaults, from files.
    #[cfg(feature = "files")]
    pub fn load_layers(paths: &[std::path::PathBuf]) -> Result<Self, ParamError> {
        let mut texts = Vec::with_capacity(paths.len());
        for path in paths {
            let text = std::fs::read_to_string(path).map_err(|source| ParamError::Io {
                path: path.display().to_string(),
                source,
            })?;
            texts.push((text, path.display().to_string()));
        }
        let layers: Vec<(&str, &str)> = texts.iter().map(|(t, o)| (t.as_str(), o.as_str())).collect();
        Self::layered(&Self::shipped_default()?, &layers)
    }

    /// Loads and validates a TOML file.
    #[cfg(feature = "files")]
    pub fn load(path: &Path) -> Result<Self, ParamError> {
        let text = std::fs::read_to_string(path).map_err(|source| ParamError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The shipped defaults.
    pub fn shipped_default() -> Result<Self, ParamError> {
        Self::from_toml(DEFAULT_CONFIG_TOML, "room_awareness/config/default.toml")
    }

    /// The room awareness as published, for comparison.
    pub fn paper() -> Result<Self, ParamError> {
        Self::from_toml(PAPER_CONFIG_TOML, "room_awareness/config/paper.toml")
    }

    /// Checks every stage.
    pub fn validate(&self) -> Result<(), ParamError> {
        let c = &self.camera;
        if c.width == 0
            || c.height == 0
            || c.width % 2 != 0
            || c.width > crate::yuyv::MAX_SIDE
            || c.height > crate::yuyv::MAX_SIDE
        {
            return Err(ParamError::Invalid(format!(
                "camera: size {}x{} must be non-empty, of even width and at most {} per side",
                c.width,
                c.height,
                crate::yuyv::MAX_SIDE
            )));
        }
        for (n, v) in [
            ("horizontal_fov_deg", c.horizontal_fov_deg),
            ("vertical_fov_deg", c.vertical_fov_deg),
        ] {
            if !(v > 1.0 && v < 179.0) {
                return Err(ParamError::Invalid(format!(
                    "camera: {n} {v} must lie in (1, 179)"
                )));
            }
        }
        if !(c.height_m.is_finite() && c.mount_pitch_deg.is_finite()) {
            return Err(ParamError::Invalid(
                "camera: height_m and mount_pitch_deg must be finite".into(),
            ));
        }
        self.tiles.validate()?;
        self.histogram.validate()?;
        self.photometric.validate()?;
        if !(self.model.n.is_finite() && self.model.n >= 0.0) {
            return Err(ParamError::Invalid(format!(
                "model: n {} must be finite and not negative",
                self.model.n
            )));
        }
        self.matching.validate()?;
        self.filter.validate()?;
        self.confidence.validate()?;
        self.controller.validate()?;
        self.gaze.validate()
    }

    /// The effective configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print the configuration: {e}\n"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_config_file_loads_and_validates() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml")
                && !path
                    .file_name()
                    .is_some_and(|n| n.to_string_lossy().contains("poses"))
            {
                RoomAwarenessParams::load(&path).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 1, "no config files in {}", dir.display());
    }

    #[test]
    fn the_shipped_default_file_equals_the_defaults_in_code() {
        assert_eq!(
            RoomAwarenessParams::shipped_default().unwrap(),
            RoomAwarenessParams::default()
        );
    }

    #[test]
    fn later_layers_change_only_the_fields_they_name_and_a_bad_field_names_its_file() {
        let venue = "[photometric]\nenabled = false\n[controller]\nhold_s = 0.8\n";
        let robot = "[camera]\nmount_pitch_deg = 1.5\n[controller]\nhold_s = 0.6\n";
        let base = RoomAwarenessParams::default();
        let p =
            RoomAwarenessParams::layered(&base, &[(venue, "venue.toml"), (robot, "robot2.toml")]).unwrap();
        assert!(!p.photometric.enabled, "the venue's");
        assert_eq!(p.camera.mount_pitch_deg, 1.5, "the robot's");
        assert_eq!(p.controller.hold_s, 0.6, "the robot's over the venue's");
        assert_eq!(
            p.controller.cooldown_s, base.controller.cooldown_s,
            "the default's"
        );
        assert_eq!(p.tiles, base.tiles);
        let typo = "[controller]\nhold = 0.6\n";
        let e =
            RoomAwarenessParams::layered(&base, &[(venue, "venue.toml"), (typo, "robot2.toml")]).unwrap_err();
        assert!(
            e.to_string().contains("robot2.toml") && e.to_string().contains("hold"),
            "{e}"
        );
        let out_of_range = "[controller]\nmin_lead = 2.0\n";
        let e = RoomAwarenessParams::layered(&base, &[(venue, "venue.toml"), (out_of_range, "robot2.toml")])
            .unwrap_err();
        assert!(e.to_string().contains("venue.toml over robot2.toml"), "{e}");
    }

    #[test]
    fn the_paper_preset_turns_off_what_this_project_adds_and_keeps_the_rest() {
        let paper = RoomAwarenessParams::paper().unwrap();
        let default = RoomAwarenessParams::default();
        // The paper's equations with a fixed N after the first copy.
        assert!(!paper.model.ramp_up);
        assert_eq!(paper.model.n, default.model.n);
        // No prior, no photometric normalisation, no added gates.
        assert_eq!(paper.matching.distance, crate::matching::DistanceKind::ChiSquare);
        assert!(!paper.photometric.enabled);
        let c = &paper.controller;
        assert!(!c.train_only_when_consistent);
        assert!(c.max_train_spread_m >= 1000.0);
        assert_eq!(c.post_fall_pause_s, 0.0);
        // A circular standard deviation is at most sqrt(-2 ln 1e-12) < 7.5.
        assert!(c.max_command_heading_spread_rad > 7.5);
        assert!(c.purge_min_reflection_share <= 0.01);
        assert!(c.confirmed_hold_s <= c.hold_s);
        assert_eq!((c.flip_min_contradiction, c.flip_min_mirror_contrast), (0.0, 0.0));
        // The paper's hard histogram thresholds.
        assert_eq!(
            (paper.histogram.dither_y, paper.histogram.dither_chroma),
            (0.0, 0.0)
        );
        assert!(default.histogram.dither_y > 0.0 && default.histogram.dither_chroma > 0.0);
        // Where the paper is silent, this project's values.
        let undithered = HistogramParams {
            dither_y: 0.0,
            dither_chroma: 0.0,
            ..default.histogram.clone()
        };
        assert_eq!(
            (paper.tiles, paper.histogram, paper.camera),
            (default.tiles.clone(), undithered, default.camera.clone())
        );
        assert_eq!(paper.filter, default.filter);
        assert_eq!(paper.confidence, default.confidence);
        assert_eq!(
            (
                c.flip_confidence,
                c.purge_confidence,
                c.min_lead,
                c.hold_s,
                c.cooldown_s
            ),
            (
                default.controller.flip_confidence,
                default.controller.purge_confidence,
                default.controller.min_lead,
                default.controller.hold_s,
                default.controller.cooldown_s
            )
        );
    }

    #[test]
    fn an_unknown_field_is_an_error_that_names_it() {
        let err = RoomAwarenessParams::from_toml("[filter]\nparticels = 3\n", "test.toml").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("particels") && msg.contains("test.toml"), "{msg}");
    }

    #[test]
    fn an_invalid_value_is_refused() {
        let err = RoomAwarenessParams::from_toml("[tiles]\ncolumns = 35\n", "t").unwrap_err();
        assert!(err.to_string().contains("columns"));
    }

    #[test]
    fn a_partial_file_keeps_the_defaults_for_the_rest() {
        let p = RoomAwarenessParams::from_toml("[filter]\nparticles = 100\n", "t").unwrap();
        assert_eq!(p.filter.particles, 100);
        assert_eq!(p.tiles, TileParams::default());
    }

    #[test]
    fn the_printed_configuration_parses_back_to_itself() {
        let p = RoomAwarenessParams::default();
        assert_eq!(
            RoomAwarenessParams::from_toml(&p.to_toml(), "printed").unwrap(),
            p
        );
    }
}
