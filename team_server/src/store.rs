//! The merged model on disk: loaded at start, written atomically (a temporary file,
//! then a rename; the previous good file is kept as `.bak`), so neither a crash nor a
//! full disk leaves a broken model where the good one was. A file that does not
//! load (truncated, corrupted, another geometry) is refused with an error naming
//! it, moved aside as `.corrupt` for inspection, and the `.bak` is used instead.
//!
//! Beside each model file, `<file>.contributors.toml` keeps its provenance: the
//! team, who it was learned from (player and key fingerprint) and who was
//! flagged as mirrored. [`Provenance::trust`] decides whether a loaded model may
//! take part in the merge: not without provenance, not learned from a key the
//! roster does not have, not learned from a robot later flagged.

use std::path::{Path, PathBuf};

use room_awareness::model::{BackgroundModel, ModelError};
use room_awareness::tiles::TileParams;

pub use protocol::provenance::{provenance_path, Contributor, Provenance};

fn load_provenance(model: &Path) -> Option<Provenance> {
    let text = std::fs::read_to_string(provenance_path(model)).ok()?;
    toml::from_str(&text).ok()
}

/// Where the venue's model lives.
#[derive(Clone, Debug)]
pub struct ModelStore {
    path: PathBuf,
}

/// What loading found.
#[derive(Debug)]
pub enum Loaded {
    /// The model and its provenance (`None`: no provenance file, or one that
    /// does not parse).
    Model(BackgroundModel, Option<Provenance>),
    /// The file was refused (why: `error`, it is now `<name>.corrupt`); this is
    /// the previous good one, `<name>.bak`.
    FromBackup {
        model: BackgroundModel,
        provenance: Option<Provenance>,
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
            Ok(model) => return Ok(Loaded::Model(model, load_provenance(&self.path))),
            Err(e) => e,
        };
        // Out of the way, so the next save does not back it up over the good one.
        let _ = std::fs::rename(&self.path, self.path.with_extension("corrupt"));
        match Self::load_file(&self.backup(), geometry) {
            Ok(model) => Ok(Loaded::FromBackup {
                model,
                provenance: load_provenance(&self.backup()),
                error,
            }),
            Err(_) => Err(error),
        }
    }

    /// Moves a model that is not trusted (and its provenance) aside as
    /// `<name>.untrusted`, so the next save does not keep it as the backup.
    pub fn set_aside(&self) {
        let aside = self.path.with_extension("untrusted");
        let _ = std::fs::rename(&self.path, &aside);
        let _ = std::fs::rename(provenance_path(&self.path), provenance_path(&aside));
    }

    /// Saves the model and its provenance, keeping the previous ones as
    /// `<name>.bak`.
    pub fn save(&self, model: &BackgroundModel, provenance: &Provenance) -> Result<(), ModelError> {
        if self.path.exists() {
            // Best effort: a failed backup must not stop the save.
            let _ = std::fs::copy(&self.path, self.backup());
            let _ = std::fs::copy(provenance_path(&self.path), provenance_path(&self.backup()));
        }
        model.save(&self.path)?;
        let text = format!(
            "# Who {} was learned from (written by team_server with it).\n{}",
            self.path.display(),
            toml::to_string(provenance).unwrap_or_default()
        );
        let path = provenance_path(&self.path);
        let tmp = provenance_path(&self.path.with_extension("tmp"));
        std::fs::write(&tmp, text)
            .and_then(|()| std::fs::rename(&tmp, &path))
            .map_err(|source| ModelError::Io {
                path: path.display().to_string(),
                source,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn a_saved_model_loads_back_and_a_broken_file_is_refused_naming_it_and_the_previous_good_one_used() {
        let dir = std::env::temp_dir().join(format!("team_server_store_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let store = ModelStore::new(&dir.join("venue.rawm"));
        let g = TileParams::default();
        assert!(matches!(store.load(&g).unwrap(), Loaded::Missing));
        let mut m = BackgroundModel::new(&g);
        m.set_carpet(Some([1.0, 2.0, 3.0]));
        let p = Provenance::of(5, &BTreeSet::from([1, 2]), &BTreeSet::new(), None);
        store.save(&m, &p).unwrap();
        assert!(matches!(store.load(&g).unwrap(), Loaded::Model(l, Some(q)) if l == m && q == p));
        store.save(&m, &p).unwrap();
        assert!(dir.join("venue.bak").exists());
        // Truncated: refused naming the file, the previous good one used.
        let good = std::fs::read(store.path()).unwrap();
        std::fs::write(store.path(), &good[..good.len() / 2]).unwrap();
        match store.load(&g).unwrap() {
            Loaded::FromBackup { model, error, .. } => {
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

    #[test]
    fn a_model_is_trusted_only_with_provenance_of_this_team_rosters_keys_and_no_flagged_contributor() {
        let keys = protocol::auth::TeamKeys::generate(5, 1..=3).unwrap();
        let roster = Some(&keys.roster);
        let good = Provenance::of(5, &BTreeSet::from([1, 2]), &BTreeSet::new(), roster);
        assert_eq!(good.trust(5, roster), Ok(()));
        assert!(good.trust(6, roster).unwrap_err().contains("team 5"));
        let flagged = Provenance::of(5, &BTreeSet::from([1, 2]), &BTreeSet::from([2]), roster);
        assert!(flagged.trust(5, roster).unwrap_err().contains("player 2"));
        // Learned with the keys of another init-team run (or forged offline).
        let other = protocol::auth::TeamKeys::generate(5, 1..=3).unwrap();
        let foreign = Provenance::of(5, &BTreeSet::from([1]), &BTreeSet::new(), Some(&other.roster));
        assert!(foreign
            .trust(5, roster)
            .unwrap_err()
            .contains("roster does not have"));
        // Without credentials on either side, keys are not compared.
        let plain = Provenance::of(5, &BTreeSet::from([1]), &BTreeSet::new(), None);
        assert_eq!(plain.trust(5, None), Ok(()));
        assert!(plain.trust(5, roster).is_err());
    }
}
