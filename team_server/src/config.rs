//! The team server's configuration file (`team_server --config FILE`, TOML):
//! the tile geometry its merged model is learned on (`[tiles]`, as the robots'
//! files set it: a contribution on another geometry is dropped, naming both),
//! the merge (`[merge]`) and the cross-check (`[crosscheck]`). Unset fields keep
//! their defaults; unknown fields are refused, naming the file.

use std::path::Path;

use room_awareness::tiles::TileParams;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::crosscheck::CrossCheckParams;
use crate::merge::MergeParams;

/// What a configuration file sets.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServiceParams {
    pub tiles: TileParams,
    pub merge: MergeParams,
    pub crosscheck: CrossCheckParams,
}

/// A configuration file that cannot be used.
#[derive(Debug, Error)]
pub enum ConfigError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

impl ServiceParams {
    /// Parses and checks TOML text; `origin` names it in errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let invalid = |message: String| ConfigError::Invalid {
            path: origin.to_string(),
            message,
        };
        let params: Self = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        params.tiles.validate().map_err(|e| invalid(e.to_string()))?;
        params.crosscheck.validate().map_err(|e| invalid(e.to_string()))?;
        Ok(params)
    }

    /// Loads and checks a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_sets_the_tiles_and_the_merge_and_keeps_the_rest_at_their_defaults() {
        let p = ServiceParams::from_toml("[tiles]\ncolumns = 36\n", "server.toml").unwrap();
        assert_eq!(p.tiles.columns, 36);
        assert_eq!(p.tiles.rows, TileParams::default().rows);
        assert_eq!(p.merge, MergeParams::default());
        assert_eq!(p.crosscheck, CrossCheckParams::default());
    }

    #[test]
    fn an_unknown_field_a_bad_geometry_or_a_bad_cross_check_is_an_error_naming_the_file() {
        let e = ServiceParams::from_toml("[tiles]\ncolumn = 36\n", "server.toml").unwrap_err();
        assert!(
            e.to_string().contains("server.toml") && e.to_string().contains("column"),
            "{e}"
        );
        let e = ServiceParams::from_toml("[tiles]\ncolumns = 0\n", "server.toml").unwrap_err();
        assert!(e.to_string().contains("server.toml"), "{e}");
        let e = ServiceParams::from_toml("[crosscheck]\nmin_centre_distance_m = 0.8\n", "server.toml")
            .unwrap_err();
        assert!(
            e.to_string().contains("server.toml") && e.to_string().contains("min_centre_distance_m"),
            "{e}"
        );
    }
}
