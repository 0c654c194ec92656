//! The merged model on disk: loaded at start, written atomically (a temporary file,
//! then a rename; the previous good file is kept as `.bak`), so neither a crash nor a
//! full disk leaves a broken model where the good one was.

use std::path::{Path, PathBuf};

use robot_agent::model::{BackgroundModel, ModelError};
use robot_agent::tiles::TileParams;

/// Where the venue's model lives.
#[derive(Clone, Debug)]
pub struct ModelStore {
    path: PathBuf,
}

/// What loading found.
#[derive(Debug)]
pub enum Loaded {
    Model(BackgroundModel),
    /// No file yet: start empty.
    Missing,
}

impl ModelStore {
    pub fn new(path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Loads the model; a missing file is not an error, a bad one is (naming the
    /// file), and so is one learned on another tile geometry.
    pub fn load(&self, geometry: &TileParams) -> Result<Loaded, ModelError> {
        if !self.path.exists() {
            return Ok(Loaded::Missing);
        }
        let model = BackgroundModel::load(&self.path)?;
        model.check_geometry(geometry).map_err(|e| ModelError::File {
            path: self.path.display().to_string(),
            source: Box::new(e),
        })?;
        Ok(Loaded::Model(model))
    }

    /// Saves the model, keeping the previous file as `<name>.bak`.
    pub fn save(&self, model: &BackgroundModel) -> Result<(), ModelError> {
        if self.path.exists() {
            let bak = self.path.with_extension("bak");
            // Best effort: a failed backup must not stop the save.
            let _ = std::fs::copy(&self.path, bak);
        }
        model.save(&self.path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_saved_model_loads_back_and_a_corrupt_file_is_an_error_naming_it() {
        let dir = std::env::temp_dir().join(format!("team_server_store_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let store = ModelStore::new(&dir.join("venue.rawm"));
        let g = TileParams::default();
        assert!(matches!(store.load(&g).unwrap(), Loaded::Missing));
        let mut m = BackgroundModel::new(&g);
        m.set_carpet(Some([1.0, 2.0, 3.0]));
        store.save(&m).unwrap();
        assert!(matches!(store.load(&g).unwrap(), Loaded::Model(l) if l == m));
        store.save(&m).unwrap();
        assert!(dir.join("venue.bak").exists());
        std::fs::write(store.path(), b"RAWM\x02\x00garbage").unwrap();
        let err = store.load(&g).unwrap_err().to_string();
        assert!(err.contains("venue.rawm"), "{err}");
        std::fs::remove_dir_all(dir).ok();
    }
}
