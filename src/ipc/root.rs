//! The directory iceoryx2 keeps its node and service files in (docs/IPC.md, "The IPC root"),
//! set by partdex and never found implicitly: iceoryx2 on its own reads
//! `./config/iceoryx2.toml` from whatever directory a process starts in and keeps its files in
//! `/tmp/iceoryx2/`, which any local user can create first (and then break every client).
//!
//! The root is, first that is set: the daemon's `--ipc-root` flag or `ipc_root` config key (a
//! client's [`IpcRoot::resolve`] argument), the `PARTDEX_IPC_ROOT` environment variable, else
//! `/tmp/partdex-<uid>/`. A missing root is created with mode 0700. An existing one must be a
//! real directory (not a symlink) owned by the current user and not writable by group or
//! others, else [`RootError`] names it and why. The shared-memory files get a prefix derived
//! from the root (`iox2_pd<hash>_`), so two roots never share a segment name either.

use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::{Path, PathBuf};

use iceoryx2::prelude::{Config, FileName, SemanticString};

/// Environment variable naming the IPC root, read by the daemon and the clients.
pub const IPC_ROOT_ENV: &str = "PARTDEX_IPC_ROOT";

/// Why an IPC root cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RootError {
    /// The root could not be created or inspected.
    #[error("IPC root {}: {source}", .path.display())]
    Io {
        /// The root.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// The root exists but is a symlink or not a directory.
    #[error("IPC root {}: is not a directory (symlinks are refused)", .path.display())]
    NotADirectory {
        /// The root.
        path: PathBuf,
    },
    /// The root belongs to another user.
    #[error("IPC root {}: owned by uid {owner}, not by this process's uid {uid}; refusing a directory another user controls", .path.display())]
    Owner {
        /// The root.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// This process's user.
        uid: u32,
    },
    /// The root is writable by its group or by others.
    #[error("IPC root {}: mode {mode:o} lets group or others write it (chmod 700)", .path.display())]
    Mode {
        /// The root.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// The root is not an absolute path iceoryx2 can hold (≤ 200 bytes, UTF-8).
    #[error("IPC root {}: must be an absolute UTF-8 path of at most 200 bytes", .path.display())]
    Name {
        /// The root.
        path: PathBuf,
    },
}

/// A checked IPC root: a private directory of this user.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcRoot {
    path: PathBuf,
}

/// This process's user id.
pub fn uid() -> u32 {
    // SAFETY: getuid has no preconditions and cannot fail.
    unsafe { libc::getuid() }
}

/// The default root of this user: `/tmp/partdex-<uid>` (not `$TMPDIR`, which a service and
/// its controllers need not share).
pub(crate) fn default_path() -> PathBuf {
    PathBuf::from(format!("/tmp/partdex-{}", uid()))
}

impl IpcRoot {
    /// The root `given`, else `PARTDEX_IPC_ROOT` (if set and not empty), else
    /// `default_path`; created (mode 0700) if missing, then checked.
    pub fn resolve(given: Option<&Path>) -> Result<Self, RootError> {
        let path = match given {
            Some(p) => p.to_path_buf(),
            None => std::env::var_os(IPC_ROOT_ENV)
                .filter(|v| !v.is_empty())
                .map(PathBuf::from)
                .unwrap_or_else(default_path),
        };
        Self::checked(path)
    }

    /// Create `path` (mode 0700, parents as needed) if missing and check it.
    pub fn checked(path: PathBuf) -> Result<Self, RootError> {
        let ok = path.is_absolute() && path.to_str().is_some_and(|s| s.len() <= 200);
        if !ok {
            return Err(RootError::Name { path });
        }
        if let Err(source) = std::fs::DirBuilder::new().recursive(true).mode(0o700).create(&path) {
            return Err(RootError::Io { path, source });
        }
        let meta = match std::fs::symlink_metadata(&path) {
            Ok(m) => m,
            Err(source) => return Err(RootError::Io { path, source }),
        };
        if !meta.file_type().is_dir() {
            return Err(RootError::NotADirectory { path });
        }
        let uid = uid();
        if meta.uid() != uid {
            return Err(RootError::Owner { path, owner: meta.uid(), uid });
        }
        let mode = meta.mode() & 0o7777;
        if mode & 0o022 != 0 {
            return Err(RootError::Mode { path, mode });
        }
        Ok(Self { path })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The iceoryx2 settings every partdex node uses: its defaults, with this root and a
    /// shared-memory prefix derived from it.
    pub fn config(&self) -> Result<Config, RootError> {
        let bad = || RootError::Name { path: self.path.clone() };
        let text = self.path.to_str().ok_or_else(bad)?;
        let mut dir = text.trim_end_matches('/').to_string();
        dir.push('/');
        let mut config = Config::default();
        let root = iceoryx2::prelude::Path::new(dir.as_bytes()).map_err(|_| bad())?;
        config.global.set_root_path(&root);
        // FNV-1a of the root's bytes: stable across processes and languages (docs/IPC.md)
        let hash = dir.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
        });
        let prefix = format!("iox2_pd{:08x}_", hash as u32);
        config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|_| bad())?;
        self.install_global(&config);
        Ok(config)
    }

    /// Make `config` iceoryx2's process-wide settings too, once per process: iceoryx2 falls back
    /// to them where it has no node's settings at hand (cleaning up a dead node whose details
    /// it cannot read), and would otherwise look for `./config/iceoryx2.toml` in the working
    /// directory. The settings go through a file in this root (iceoryx2 takes the global
    /// settings only from a file), written to a temporary name and renamed. Failing to is not
    /// an error: every partdex node passes its settings explicitly anyway.
    fn install_global(&self, config: &Config) {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            let Ok(text) = toml::to_string(config) else { return };
            let file = self.path.join("iceoryx2.toml");
            let tmp = self.path.join(format!(".iceoryx2.toml.{}", std::process::id()));
            if std::fs::write(&tmp, text).is_err() || std::fs::rename(&tmp, &file).is_err() {
                let _ = std::fs::remove_file(&tmp);
                return;
            }
            let Some(name) = file.to_str() else { return };
            if let Ok(path) = iceoryx2::prelude::FilePath::new(name.as_bytes()) {
                let _ = Config::setup_global_config_from_file(&path);
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn scratch(tag: &str) -> PathBuf {
        let p =
            std::env::temp_dir().join(format!("partdex-root-test-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        p
    }

    #[test]
    fn a_missing_root_is_created_private() {
        let p = scratch("new").join("ipc");
        let root = IpcRoot::checked(p.clone()).expect("created");
        let mode = std::fs::metadata(&p).expect("exists").permissions().mode() & 0o777;
        assert_eq!(mode, 0o700);
        let c = root.config().expect("config");
        assert_eq!(c.global.root_path().as_bytes(), format!("{}/", p.display()).as_bytes());
        assert!(c.global.prefix.as_bytes().starts_with(b"iox2_pd"));
        let _ = std::fs::remove_dir_all(p.parent().expect("parent"));
    }

    #[test]
    fn open_symlinked_and_relative_roots_are_refused() {
        let p = scratch("open");
        std::fs::create_dir_all(&p).expect("mkdir");
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o777)).expect("chmod");
        let e = IpcRoot::checked(p.clone()).expect_err("world-writable");
        assert!(matches!(e, RootError::Mode { mode: 0o777, .. }), "{e}");
        assert!(e.to_string().contains("chmod 700"), "{e}");
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o700)).expect("chmod");
        let link = scratch("link");
        std::os::unix::fs::symlink(&p, &link).expect("symlink");
        let e = IpcRoot::checked(link.clone()).expect_err("symlink");
        assert!(matches!(e, RootError::NotADirectory { .. }), "{e}");
        let e = IpcRoot::checked(PathBuf::from("relative/root")).expect_err("relative");
        assert!(matches!(e, RootError::Name { .. }), "{e}");
        let _ = std::fs::remove_file(link);
        let _ = std::fs::remove_dir_all(p);
    }
}
