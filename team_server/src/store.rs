//! The merged model on disk: loaded at start, written atomically (a temporary file,
//! then a rename; the previous good file is kept as `.bak`), so neither a crash nor a
//! full disk leaves a broken model where the good one was. A file that does not
//! load (truncated, corrupted, another geometry) is refused with an error naming
//! it, moved aside as `.corrupt` for inspection, and the `.bak` is used instead.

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
    /// The file was refused (why: `error`, it is now `<name>.corrupt`); this is
    /// the previous good one, `<name>.bak`.
    FromBackup {
        model: BackgroundModel,
        error: ModelError,
    },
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

    fn backup(&self) -> PathBuf {
        self.path.with_extension("bak")
    }

    fn load_file(path: &Path, geometry: &TileParams) -> Result<BackgroundModel, ModelError> {
        let model = BackgroundModel::load(path)?;
        model.check_geometry(geometry).map_err(|e| ModelError::File {
            path: path.display().to_string(),
            source: Box::new(e),
        })?;
        Ok(model)
    }

    /// Loads the model; a missing file is not an error. A bad one (or one
    /// learned on another tile geometry) is moved aside as `.corrupt` and the
    /// previous good file used; without one, the error names the file.
    pub fn load(&self, geometry: &TileParams) -> Result<Loaded, ModelError> {
        if !self.path.exists() {
            return Ok(Loaded::Missing);
        }
        let error = match Self::load_file(&self.path, geometry) {
            Ok(model) => return Ok(Loaded::Model(model)),
            Err(e) => e,
        };
        // Out of the way, so the next save does not back it up over the good one.
        let _ = std::fs::rename(&self.path, self.path.with_extension("corrupt"));
        match Self::load_file(&self.backup(), geometry) {
            Ok(model) => Ok(Loaded::FromBackup { model, error }),
            Err(_) => Err(error),
        }
    }

    /// Saves the model, keeping the previous file as `<name>.bak`.
    pub fn save(&self, model: &BackgroundModel) -> Result<(), ModelError> {
        if self.path.exists() {
            // Best effort: a failed backup must not stop the save.
            let _ = std::fs::copy(&self.path, self.backup());
        }
        model.save(&self.path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_saved_model_loads_back_and_a_broken_file_is_refused_naming_it_and_the_previous_good_one_used() {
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
        // Truncated: refused naming the file, the previous good one used.
        let good = std::fs::read(store.path()).unwrap();
        std::fs::write(store.path(), &good[..good.len() / 2]).unwrap();
        match store.load(&g).unwrap() {
            Loaded::FromBackup { model, error } => {
                assert_eq!(model, m);
                assert!(error.to_string().contains("venue.rawm"), "{error}");
            }
            other => panic!("{other:?}"),
        }
        assert!(dir.join("venue.corrupt").exists());
        // Corrupted, and no good backup either: an error naming the file.
        std::fs::remove_file(dir.join("venue.bak")).unwrap();
        std::fs::write(store.path(), b"RAWM\x02\x00garbage").unwrap();
        let err = store.load(&g).unwrap_err().to_string();
        assert!(err.contains("venue.rawm"), "{err}");
        std::fs::remove_dir_all(dir).ok();
    }
}
