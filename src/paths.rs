//! Where the daemon's files come from: the data directory, the model, bank and hand inside it,
//! and the daemon's config file ([`DaemonConfig`], TOML).
//!
//! Order (first that is set wins; README.md, "Run it as a service"):
//! - config file: `--config FILE`, then the `PARTDEX_CONFIG` environment variable, else none;
//! - data directory: `--data-dir`, then `PARTDEX_DATA`, then the config's `data_dir` (relative to
//!   the config file's folder), then `weights/` in the current directory if it exists (the
//!   checkout, as before), then the source tree's `weights/` (known when the crate was built);
//! - model, bank, hand: `--weights`/`--bank`/`--hand` (relative to the current directory), then
//!   the config's `weights`/`bank`/`hand` (relative to the data directory), then the default
//!   file names ([`DEFAULT_WEIGHTS_FILE`], …) in the data directory;
//! - sample objects: `objects/` in the data directory.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::engine::Capacities;
use crate::files::EngineFiles;
use crate::ipc::server::WaitMode;
use crate::model::WeightStorage;

/// Environment variable naming the data directory.
pub const DATA_ENV: &str = "PARTDEX_DATA";
/// Environment variable naming the config file.
pub const CONFIG_ENV: &str = "PARTDEX_CONFIG";
/// The default model's file name in the data directory.
pub const DEFAULT_WEIGHTS_FILE: &str = "partdex-compact-wide.safetensors";
/// The default bank's file name in the data directory.
pub const DEFAULT_BANK_FILE: &str = "descriptions-minilm.safetensors";
/// The default hand's file name in the data directory.
pub const DEFAULT_HAND_FILE: &str = "hand-standin-right.safetensors";
/// The sample objects' folder in the data directory.
pub const OBJECTS_DIR: &str = "objects";
/// The data directory of a checkout, relative to the current directory.
pub const CHECKOUT_DATA_DIR: &str = "weights";
/// The source tree's data directory (where the crate was built).
pub const SOURCE_DATA_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/weights");

/// Weight storage as the config file spells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
pub enum StorageName {
    /// [`WeightStorage::AsStored`].
    #[serde(rename = "as-stored")]
    AsStored,
    /// [`WeightStorage::F32`].
    #[serde(rename = "f32")]
    F32,
    /// [`WeightStorage::F16`].
    #[serde(rename = "f16")]
    F16,
    /// [`WeightStorage::BF16`].
    #[serde(rename = "bf16")]
    Bf16,
}

impl From<StorageName> for WeightStorage {
    fn from(s: StorageName) -> Self {
        match s {
            StorageName::AsStored => WeightStorage::AsStored,
            StorageName::F32 => WeightStorage::F32,
            StorageName::F16 => WeightStorage::F16,
            StorageName::Bf16 => WeightStorage::BF16,
        }
    }
}

/// Wait mode as the config file spells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaitName {
    /// [`WaitMode::Block`].
    Block,
    /// [`WaitMode::SpinThenBlock`].
    SpinThenBlock,
    /// [`WaitMode::Spin`].
    Spin,
}

impl From<WaitName> for WaitMode {
    fn from(w: WaitName) -> Self {
        match w {
            WaitName::Block => WaitMode::Block,
            WaitName::SpinThenBlock => WaitMode::SpinThenBlock,
            WaitName::Spin => WaitMode::Spin,
        }
    }
}

/// The daemon's config file (`docs/partdex.toml` lists every key with its default). Every key is
/// optional; a flag overrides it; an unknown key or a wrong type is an error naming the key.
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    /// Data directory (relative: to the config file's folder).
    pub data_dir: Option<PathBuf>,
    /// Model file (relative: in the data directory) or `synth:CONFIG:SEED`.
    pub weights: Option<String>,
    /// Bank file (relative: in the data directory).
    pub bank: Option<PathBuf>,
    /// Hand file (relative: in the data directory).
    pub hand: Option<PathBuf>,
    /// How weights are kept in memory.
    pub storage: Option<StorageName>,
    /// Run even if the model's `text_encoder` differs from the bank's.
    pub allow_encoder_mismatch: Option<bool>,
    /// Worker threads.
    pub threads: Option<usize>,
    /// Capacity: points per request.
    pub max_points: Option<usize>,
    /// Capacity: parts per request.
    pub max_parts: Option<usize>,
    /// Capacity: samples per part.
    pub max_samples: Option<usize>,
    /// Capacity: candidates per request.
    pub max_candidates: Option<usize>,
    /// Service prefix.
    pub prefix: Option<String>,
    /// How to wait between requests.
    pub wait: Option<WaitName>,
    /// Poll window after each request in spin-then-block mode (µs).
    pub spin_us: Option<u64>,
    /// Heartbeat period (ms).
    pub heartbeat_ms: Option<u64>,
    /// Most clients connected at once.
    pub max_clients: Option<usize>,
    /// Most requests waiting in the daemon's queue.
    pub queue: Option<usize>,
    /// Least time between the starts of two reloads (ms; default 2000).
    pub reload_interval_ms: Option<u64>,
    /// The directory iceoryx2 keeps its files in (absolute; default `PARTDEX_IPC_ROOT`, else
    /// `/tmp/partdex-<uid>/`; docs/IPC.md, "The IPC root").
    pub ipc_root: Option<PathBuf>,
}

/// Largest config file read (bytes): a config is a few hundred bytes, and `--config
/// /dev/zero` must not read without end.
pub const MAX_CONFIG_BYTES: u64 = 64 * 1024;

/// Why a config file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("config file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// The file is not a regular file (a directory, a device) or is larger than
    /// [`MAX_CONFIG_BYTES`].
    #[error("config file {}: {reason}", path.display())]
    NotAConfig {
        /// The file.
        path: PathBuf,
        /// What it is instead.
        reason: String,
    },
    /// The file is not valid TOML, has an unknown key or a value of the wrong type (the
    /// message names the key and shows its line).
    #[error("config file {path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The TOML reader's message.
        message: String,
    },
}

impl DaemonConfig {
    /// Parse a config from TOML text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })
    }

    /// Read and parse a config file: a regular file of at most [`MAX_CONFIG_BYTES`].
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        use std::io::Read;
        let read = |source| ConfigError::Read { path: path.to_path_buf(), source };
        let not = |reason: String| ConfigError::NotAConfig { path: path.to_path_buf(), reason };
        if let Some(kind) = crate::error::not_a_regular_file(path).map_err(read)? {
            return Err(not(format!("is not a regular file ({kind})")));
        }
        let file = std::fs::File::open(path).map_err(read)?;
        let mut text = String::new();
        file.take(MAX_CONFIG_BYTES + 1).read_to_string(&mut text).map_err(read)?;
        if text.len() as u64 > MAX_CONFIG_BYTES {
            return Err(not(format!("is larger than {MAX_CONFIG_BYTES} bytes")));
        }
        Self::parse(&text, path)
    }
}

/// Where a setting came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// A command-line flag.
    Flag,
    /// An environment variable.
    Env,
    /// The config file.
    Config,
    /// `weights/` in the current directory (a checkout).
    Checkout,
    /// The source tree the binary was built from.
    SourceTree,
    /// The default file name in the data directory.
    DataDir,
    /// Not set (no config file).
    Unset,
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Source::Flag => "flag",
            Source::Env => "env",
            Source::Config => "config",
            Source::Checkout => "default: weights/ in the current directory",
            Source::SourceTree => "default: the source tree's weights/",
            Source::DataDir => "default name in the data dir",
            Source::Unset => "none",
        })
    }
}

/// A resolved setting and where it came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Resolved<T> {
    /// The value.
    pub value: T,
    /// Where it came from.
    pub source: Source,
}

fn pick<T>(flag: Option<T>, config: Option<T>, default: T) -> Resolved<T> {
    match (flag, config) {
        (Some(value), _) => Resolved { value, source: Source::Flag },
        (None, Some(value)) => Resolved { value, source: Source::Config },
        (None, None) => Resolved { value: default, source: Source::DataDir },
    }
}

/// What the resolution reads: the flags given, the environment, the config file.
#[derive(Debug, Clone, Default)]
pub struct Lookup {
    /// `--config`.
    pub config_flag: Option<PathBuf>,
    /// `PARTDEX_CONFIG`.
    pub config_env: Option<PathBuf>,
    /// `--data-dir`.
    pub data_dir_flag: Option<PathBuf>,
    /// `PARTDEX_DATA`.
    pub data_dir_env: Option<PathBuf>,
    /// `--weights`.
    pub weights: Option<String>,
    /// `--bank`.
    pub bank: Option<PathBuf>,
    /// `--hand`.
    pub hand: Option<PathBuf>,
    /// Never fall back to `weights/` in the current directory (the daemon: it reads only
    /// files it was given or that its build names; docs/IPC.md, "The IPC root").
    pub no_checkout: bool,
}

impl Lookup {
    /// The config file to read (flag, then environment), if any.
    pub fn config_file(&self) -> Resolved<Option<PathBuf>> {
        match (&self.config_flag, &self.config_env) {
            (Some(p), _) => Resolved { value: Some(p.clone()), source: Source::Flag },
            (None, Some(p)) => Resolved { value: Some(p.clone()), source: Source::Env },
            (None, None) => Resolved { value: None, source: Source::Unset },
        }
    }

    /// Fill the environment fields from `PARTDEX_CONFIG` and `PARTDEX_DATA` (empty: unset).
    pub fn with_env(mut self) -> Self {
        let var = |k| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
        self.config_env = var(CONFIG_ENV);
        self.data_dir_env = var(DATA_ENV);
        self
    }

    /// Resolve every path; `config` is the parsed config file (read from
    /// [`Lookup::config_file`]) if there is one.
    pub fn resolve(&self, config: Option<&DaemonConfig>) -> Paths {
        let config_file = self.config_file();
        let empty = DaemonConfig::default();
        let cfg = config.unwrap_or(&empty);
        let config_dir = config_file
            .value
            .as_deref()
            .and_then(Path::parent)
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let data_dir = if let Some(d) = &self.data_dir_flag {
            Resolved { value: d.clone(), source: Source::Flag }
        } else if let Some(d) = &self.data_dir_env {
            Resolved { value: d.clone(), source: Source::Env }
        } else if let Some(d) = &cfg.data_dir {
            Resolved { value: config_dir.join(d), source: Source::Config }
        } else if !self.no_checkout && Path::new(CHECKOUT_DATA_DIR).is_dir() {
            Resolved { value: PathBuf::from(CHECKOUT_DATA_DIR), source: Source::Checkout }
        } else {
            Resolved { value: PathBuf::from(SOURCE_DATA_DIR), source: Source::SourceTree }
        };
        let dir = data_dir.value.clone();
        let in_dir = |p: &Path| dir.join(p);
        let weights = pick(
            self.weights.clone(),
            cfg.weights.as_ref().map(|w| {
                if w.starts_with("synth:") {
                    w.clone()
                } else {
                    in_dir(Path::new(w)).display().to_string()
                }
            }),
            in_dir(Path::new(DEFAULT_WEIGHTS_FILE)).display().to_string(),
        );
        let bank = pick(
            self.bank.clone(),
            cfg.bank.as_deref().map(in_dir),
            in_dir(Path::new(DEFAULT_BANK_FILE)),
        );
        let hand = pick(
            self.hand.clone(),
            cfg.hand.as_deref().map(in_dir),
            in_dir(Path::new(DEFAULT_HAND_FILE)),
        );
        let objects = Resolved { value: in_dir(Path::new(OBJECTS_DIR)), source: Source::DataDir };
        Paths { config: config_file, data_dir, weights, bank, hand, objects }
    }
}

/// A file that should be there is not.
#[derive(Debug, thiserror::Error)]
#[error(
    "{what} file {} not found ({from}; data dir {} from {data_source}); set \
     --data-dir, {DATA_ENV} or the config's data_dir, or pass the file's flag",
    path.display(),
    data_dir.display()
)]
pub struct MissingFile {
    /// Which file (`model`, `bank`, `hand`).
    pub what: &'static str,
    /// Where it was looked for.
    pub path: PathBuf,
    /// Where that path came from.
    pub from: Source,
    /// The data directory.
    pub data_dir: PathBuf,
    /// Where the data directory came from.
    pub data_source: Source,
}

/// Everything resolved.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Paths {
    /// The config file read (or none).
    pub config: Resolved<Option<PathBuf>>,
    /// The data directory.
    pub data_dir: Resolved<PathBuf>,
    /// Model file or `synth:` spec.
    pub weights: Resolved<String>,
    /// Bank file.
    pub bank: Resolved<PathBuf>,
    /// Hand file.
    pub hand: Resolved<PathBuf>,
    /// Sample objects' folder.
    pub objects: Resolved<PathBuf>,
}

impl Paths {
    /// Check that the files not named by a flag exist (a flag's file, and one that exists but
    /// is not a regular file, are left to the loader, whose error names it).
    pub fn check(&self) -> Result<(), MissingFile> {
        let weights = Path::new(&self.weights.value);
        let files = [
            ("model", weights, self.weights.source, self.weights.value.starts_with("synth:")),
            ("bank", self.bank.value.as_path(), self.bank.source, false),
            ("hand", self.hand.value.as_path(), self.hand.source, false),
        ];
        for (what, path, source, spec) in files {
            // a path that exists but is no regular file is left to the loader, which says what
            // it is ("is not a regular file (a directory)")
            if source != Source::Flag && !spec && !path.exists() {
                return Err(MissingFile {
                    what,
                    path: path.to_path_buf(),
                    from: source,
                    data_dir: self.data_dir.value.clone(),
                    data_source: self.data_dir.source,
                });
            }
        }
        Ok(())
    }

    /// The engine files these paths name, with the given settings.
    pub fn engine_files(
        &self,
        storage: WeightStorage,
        caps: Capacities,
        allow_encoder_mismatch: bool,
    ) -> EngineFiles {
        EngineFiles {
            weights: self.weights.value.clone(),
            bank: self.bank.value.clone(),
            hand: self.hand.value.clone(),
            storage,
            caps,
            allow_encoder_mismatch,
        }
    }

    /// One line per setting: name, value, where it came from (`partdex-infer paths`).
    pub fn report(&self) -> String {
        let config = match &self.config.value {
            Some(p) => p.display().to_string(),
            None => "-".into(),
        };
        let rows = [
            ("config", config, self.config.source),
            ("data dir", self.data_dir.value.display().to_string(), self.data_dir.source),
            ("model", self.weights.value.clone(), self.weights.source),
            ("bank", self.bank.value.display().to_string(), self.bank.source),
            ("hand", self.hand.value.display().to_string(), self.hand.source),
            ("objects", self.objects.value.display().to_string(), self.objects.source),
        ];
        rows.iter().map(|(k, v, s)| format!("{k:<9} {v}  ({s})\n")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_names_match_the_shipped_defaults() {
        let join = |f: &str| format!("{CHECKOUT_DATA_DIR}/{f}");
        assert_eq!(join(DEFAULT_WEIGHTS_FILE), crate::files::DEFAULT_WEIGHTS);
        assert_eq!(join(DEFAULT_BANK_FILE), crate::files::DEFAULT_BANK);
        assert_eq!(join(DEFAULT_HAND_FILE), crate::files::DEFAULT_HAND);
    }

    #[test]
    fn flags_beat_env_beat_config() {
        let cfg = DaemonConfig {
            data_dir: Some("d".into()),
            bank: Some("b.safetensors".into()),
            ..Default::default()
        };
        let mut l = Lookup {
            config_flag: Some("/etc/partdex/p.toml".into()),
            data_dir_env: Some("/env".into()),
            hand: Some("h".into()),
            ..Default::default()
        };
        let p = l.resolve(Some(&cfg));
        assert_eq!(
            (p.data_dir.value.as_path(), p.data_dir.source),
            (Path::new("/env"), Source::Env)
        );
        assert_eq!(p.bank.value, Path::new("/env/b.safetensors"));
        assert_eq!((p.hand.value.as_path(), p.hand.source), (Path::new("h"), Source::Flag));
        assert_eq!(p.weights.source, Source::DataDir);
        l.data_dir_env = None;
        let p = l.resolve(Some(&cfg));
        assert_eq!(p.data_dir.value, Path::new("/etc/partdex/d"));
        l.data_dir_flag = Some("/flag".into());
        assert_eq!(l.resolve(Some(&cfg)).data_dir.source, Source::Flag);
    }

    #[test]
    fn bad_configs_name_the_key() {
        let p = Path::new("x.toml");
        let e = DaemonConfig::parse("max_pointz = 3\n", p).unwrap_err().to_string();
        assert!(e.contains("max_pointz"), "{e}");
        let e = DaemonConfig::parse("max_points = \"many\"\n", p).unwrap_err().to_string();
        assert!(e.contains("max_points"), "{e}");
        let e = DaemonConfig::parse("wait = \"sometimes\"\n", p).unwrap_err().to_string();
        assert!(e.contains("wait"), "{e}");
        let c = DaemonConfig::parse("wait = \"spin-then-block\"\nstorage = \"bf16\"\n", p).unwrap();
        assert_eq!((c.wait, c.storage), (Some(WaitName::SpinThenBlock), Some(StorageName::Bf16)));
    }
}
