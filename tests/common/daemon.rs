//! The real `partdex-infer serve` binary as a child process, for the IPC tests.

use std::path::{Path, PathBuf};
use std::process::Child;
#[cfg(feature = "cli")]
use std::process::{Command, Stdio};

use partdex::engine::Capacities;
use partdex::files::EngineFiles;
use partdex::model::WeightStorage;

/// The daemons of one test binary run one at a time (they share two cores with the tests).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Hold this while a daemon runs.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// The crate root.
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A daemon child process, killed (SIGKILL) when dropped.
pub struct Daemon(pub Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Start `partdex-infer serve` under `prefix` with `files` and `extra` arguments (the binary
/// exists with the feature `cli`).
#[cfg(feature = "cli")]
pub fn spawn_with(prefix: &str, files: &EngineFiles, extra: &[&str]) -> Daemon {
    let child = Command::new(env!("CARGO_BIN_EXE_partdex-infer"))
        .current_dir(root())
        .args(["serve", "--prefix", prefix, "--weights", &files.weights, "--threads", "2"])
        .arg("--bank")
        .arg(&files.bank)
        .arg("--hand")
        .arg(&files.hand)
        .args(extra)
        // PARTDEX_TEST_DAEMON_LOG=debug shows what the daemons of a failing test did
        .env(
            "PARTDEX_LOG",
            std::env::var("PARTDEX_TEST_DAEMON_LOG").unwrap_or_else(|_| "warn".into()),
        )
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start partdex-infer serve");
    Daemon(child)
}

/// Start `partdex-infer serve` under `prefix` with `files`.
#[cfg(feature = "cli")]
pub fn spawn(prefix: &str, files: &EngineFiles) -> Daemon {
    spawn_with(prefix, files, &[])
}

/// The shipped model, bank and hand.
pub fn default_files() -> EngineFiles {
    EngineFiles {
        weights: root().join(partdex::files::DEFAULT_WEIGHTS).display().to_string(),
        bank: root().join(partdex::files::DEFAULT_BANK),
        hand: root().join(partdex::files::DEFAULT_HAND),
        storage: WeightStorage::AsStored,
        caps: Capacities::default(),
        allow_encoder_mismatch: false,
    }
}

/// The tiny fixture model, bank and hand.
pub fn tiny_files() -> EngineFiles {
    EngineFiles {
        weights: super::fixture("tiny-f32.safetensors").display().to_string(),
        bank: super::fixture("tiny-bank.safetensors"),
        hand: super::fixture("hand-test.safetensors"),
        storage: WeightStorage::AsStored,
        caps: Capacities::default(),
        allow_encoder_mismatch: false,
    }
}

/// A service prefix unique to this process and `tag`.
pub fn prefix(tag: &str) -> String {
    format!("partdex-test-{}-{tag}", std::process::id())
}

/// The shipped sample objects, sorted.
pub fn objects() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("weights/objects"))
        .expect("weights/objects")
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "ply")) // not views/ (partial views)
        .collect();
    v.sort();
    v
}

/// Fill `r` with the cloud `pc` (its category, labels, points and mask), `task`, `seed` and
/// `samples` per part, refinement off: the unrefined pipeline the in-process answers of the
/// IPC tests are computed with.
#[cfg(feature = "ipc")]
pub fn fill_unrefined(
    r: &mut partdex::ipc::GraspRequest,
    pc: &partdex::ply::PointCloud,
    task: &str,
    seed: u64,
    samples: u32,
) {
    let labels: Vec<&str> = pc.part_labels.iter().map(String::as_str).collect();
    let cat = pc.category.clone().unwrap_or_default();
    let mask = pc.part_mask.clone().unwrap_or_default();
    assert!(partdex::ipc::Client::fill_cloud(r, &cat, task, &labels, &pc.points, &mask));
    r.seed = seed;
    r.samples_per_part = samples;
    r.set_refine_off();
}
