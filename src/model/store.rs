//! Where a task put over the network finds its robot model: by *name*, inside one model
//! directory, never by a host path. A name is a relative path of plain components (no root,
//! no `..`, no `.`), at most [`MAX_NAME_BYTES`] long; in a directory it must resolve — after
//! symbolic links — to a regular file inside that directory, read at most
//! [`super::MAX_URDF_BYTES`]. The shipped models are also built into the binary
//! ([`ModelStore::Builtin`]), so a service started from any folder knows them.
//!
//! Every refusal reads the same for a name that is malformed, missing, outside the directory or
//! not a regular file, and lists the names the store has: a remote peer learns nothing about
//! the host's files.

use super::{read_capped, ModelError, MAX_URDF_BYTES};
use std::path::{Component, Path, PathBuf};

/// Longest model name \[bytes\].
pub const MAX_NAME_BYTES: usize = 255;
/// Most names listed in a refusal.
const MAX_LISTED: usize = 32;

/// The shipped models: (name, URDF text).
pub const BUILTIN: [(&str, &str); 4] = [
    ("panda.urdf", include_str!("../../models/panda.urdf")),
    ("two_link_planar.urdf", include_str!("../../models/two_link_planar.urdf")),
    ("two_link_vertical.urdf", include_str!("../../models/two_link_vertical.urdf")),
    ("ur5.urdf", include_str!("../../models/ur5.urdf")),
];

/// The models a service offers to remote tasks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ModelStore {
    /// The shipped models, built in.
    Builtin,
    /// The URDF files of one directory (and its subdirectories).
    Dir(PathBuf),
}

/// `true` for a name of plain relative components within the length bound.
pub fn is_plain_name(name: &Path) -> bool {
    let s = name.as_os_str();
    !s.is_empty()
        && s.len() <= MAX_NAME_BYTES
        && name.components().all(|c| matches!(c, Component::Normal(_)))
        && name.to_str().is_some()
}

impl ModelStore {
    /// The names this store offers (sorted; a directory's `*.urdf` files at its top level).
    pub fn names(&self) -> Vec<String> {
        match self {
            Self::Builtin => BUILTIN.iter().map(|(n, _)| (*n).to_string()).collect(),
            Self::Dir(d) => {
                let mut v: Vec<String> = std::fs::read_dir(d)
                    .map(|it| {
                        it.filter_map(Result::ok)
                            .filter_map(|e| e.file_name().into_string().ok())
                            .filter(|n| n.ends_with(".urdf"))
                            .take(4 * MAX_LISTED)
                            .collect()
                    })
                    .unwrap_or_default();
                v.sort();
                v.truncate(MAX_LISTED);
                v
            }
        }
    }

    /// What a refusal says.
    fn refusal(&self, name: &Path) -> ModelError {
        let shown: String = name.to_string_lossy().chars().take(80).collect();
        let r#where = match self {
            Self::Builtin => "the service's built-in models".to_string(),
            Self::Dir(_) => "the service's model directory".to_string(),
        };
        ModelError::Io {
            file: format!("model.urdf = \"{shown}\""),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!(
                    "a task sent to the service names its model by file name in {where} \
                     (no absolute path, no `..`); available: {}",
                    self.names().join(", ")
                ),
            ),
        }
    }

    /// The URDF text of `name`, with the name to report in errors.
    ///
    /// # Errors
    /// One [`ModelError::Io`] for every name the store does not have (see the module docs).
    pub fn read(&self, name: &Path) -> Result<(String, String), ModelError> {
        if !is_plain_name(name) {
            return Err(self.refusal(name));
        }
        let key = name.to_string_lossy().into_owned();
        match self {
            Self::Builtin => BUILTIN
                .iter()
                .find(|(n, _)| *n == key)
                .map(|(n, text)| ((*text).to_string(), format!("built-in {n}")))
                .ok_or_else(|| self.refusal(name)),
            Self::Dir(d) => {
                let root = d.canonicalize().map_err(|_| self.refusal(name))?;
                let file = root.join(name).canonicalize().map_err(|_| self.refusal(name))?;
                if !file.starts_with(&root) {
                    return Err(self.refusal(name));
                }
                let text = read_capped(&file, MAX_URDF_BYTES).map_err(|_| self.refusal(name))?;
                Ok((text, key))
            }
        }
    }

    /// The store of a local model file's directory (what a client that runs its own service
    /// offers it).
    pub fn around(urdf: &Path) -> Self {
        match urdf.parent() {
            Some(p) if !p.as_os_str().is_empty() => Self::Dir(p.to_path_buf()),
            _ => Self::Dir(PathBuf::from(".")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_must_be_plain() {
        for bad in ["", "/etc/passwd", "../ur5.urdf", "a/../ur5.urdf", "./ur5.urdf", "/dev/zero"] {
            assert!(!is_plain_name(Path::new(bad)), "{bad}");
        }
        assert!(!is_plain_name(Path::new(&"a".repeat(MAX_NAME_BYTES + 1))));
        for good in ["ur5.urdf", "arms/ur5.urdf"] {
            assert!(is_plain_name(Path::new(good)), "{good}");
        }
    }

    #[test]
    fn refusals_read_the_same_and_list_the_store() {
        let dir = ModelStore::Dir(PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models")));
        let text = |n: &str| dir.read(Path::new(n)).unwrap_err().to_string();
        let missing = text("missing.urdf");
        assert!(missing.contains("available: panda.urdf, two_link_planar.urdf"), "{missing}");
        // A file that exists (the task folder's) and one that does not: the same reason.
        let a = text("tasks");
        let b = text("../Cargo.toml");
        for t in [&a, &b] {
            assert_eq!(t.split_once("\": ").unwrap().1, missing.split_once("\": ").unwrap().1);
        }
        assert!(dir.read(Path::new("ur5.urdf")).is_ok());
        assert!(ModelStore::Builtin.read(Path::new("ur5.urdf")).is_ok());
        assert!(ModelStore::Builtin.read(Path::new("../models/ur5.urdf")).is_err());
    }
}
