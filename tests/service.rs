//! The daemon as a user installs it: the real binary run from a temporary directory outside the
//! checkout, with a data directory holding only the tiny fixture model, bank and hand, and a
//! config file. `serve --config` answers and stops on SIGTERM; `paths` shows where everything
//! came from; a bad config is refused naming the key; SIGHUP reloads the model (a corrupt file
//! leaves the old model serving and shows on the health service; a valid one is swapped in).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::daemon::{prefix, serial, Daemon};
use common::model::OwnedRequest;
use partdex::ipc::types::read_str;
use partdex::ipc::Client;

const T: Duration = Duration::from_secs(60);
const BIN: &str = env!("CARGO_BIN_EXE_partdex-infer");

/// A fresh directory under the system's temporary directory (not the checkout).
fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("partdex-service-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("data")).unwrap();
    d
}

/// Copy the tiny fixtures into `dir/data` under the given names (model, bank, hand).
fn fill_data(dir: &Path, names: [&str; 3]) {
    let sources = ["tiny-f32.safetensors", "tiny-bank.safetensors", "hand-test.safetensors"];
    for (src, name) in sources.iter().zip(names) {
        std::fs::copy(common::fixture(src), dir.join("data").join(name)).unwrap();
    }
}

/// `partdex-infer ARGS` in `dir`, without PARTDEX_* variables from the caller.
fn command(dir: &Path, args: &[&str]) -> Command {
    // PARTDEX_TEST_BIN: the same tests against another build, e.g. the one `cargo install` put
    // outside the checkout (.ci/run does that)
    let mut c = Command::new(std::env::var("PARTDEX_TEST_BIN").unwrap_or(BIN.into()));
    c.current_dir(dir)
        .args(args)
        .env_remove("PARTDEX_DATA")
        .env_remove("PARTDEX_CONFIG")
        .env("PARTDEX_LOG", std::env::var("PARTDEX_TEST_DAEMON_LOG").unwrap_or("warn".into()));
    c
}

fn run(dir: &Path, args: &[&str]) -> Output {
    command(dir, args).output().unwrap()
}

fn spawn(dir: &Path, args: &[&str]) -> Daemon {
    let child: Child =
        command(dir, args).stdout(Stdio::null()).stderr(Stdio::inherit()).spawn().unwrap();
    Daemon(child)
}

fn signal(d: &Daemon, sig: &str) {
    let pid = d.0.id().to_string();
    assert!(Command::new("kill").args([sig, &pid]).status().unwrap().success());
}

/// One tiny request; returns the reply's model id.
fn ask(client: &Client, seed: u64) -> String {
    let req = OwnedRequest::from_fixture("tiny");
    let reply = client
        .call(T, |r| {
            assert!(Client::fill_cloud(r, "mug", "use", &req.labels, &req.points, &req.mask));
            r.seed = seed;
            r.samples_per_part = 1;
        })
        .unwrap();
    read_str(&reply.model_id).unwrap().to_string()
}

fn stop(mut d: Daemon) {
    signal(&d, "-TERM");
    let start = Instant::now();
    let status = loop {
        if let Some(s) = d.0.try_wait().unwrap() {
            break s;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "SIGTERM ignored");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status:?}");
}

#[test]
fn serve_with_a_config_from_outside_the_checkout_answers_and_stops_on_sigterm() {
    let _serial = serial();
    let dir = temp_dir("serve");
    // the default file names, found in the config's data dir
    fill_data(
        &dir,
        [
            "partdex-compact-wide.safetensors",
            "descriptions-minilm.safetensors",
            "hand-standin-right.safetensors",
        ],
    );
    let p = prefix("service");
    let config =
        format!("data_dir = \"data\"\nprefix = \"{p}\"\nthreads = 2\nheartbeat_ms = 100\n");
    std::fs::write(dir.join("partdex.toml"), config).unwrap();

    let out = run(&dir, &["paths", "--config", "partdex.toml"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
    let line = |k: &str| text.lines().find(|l| l.starts_with(k)).unwrap_or("").to_string();
    assert!(line("config").contains("partdex.toml") && line("config").contains("(flag)"), "{text}");
    assert!(line("data dir").starts_with("data dir  data  (config)"), "{text}");
    assert!(line("model").contains("data/partdex-compact-wide.safetensors"), "{text}");
    assert!(line("model").contains("default name in the data dir"), "{text}");
    // the environment names the config too, and a flag beats the config's data dir
    let out = command(&dir, &["paths", "--data-dir", "/nowhere"])
        .env("PARTDEX_CONFIG", "partdex.toml")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("partdex.toml  (env)") && text.contains("/nowhere  (flag)"), "{text}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("/nowhere/partdex-compact-wide"), "{err}");

    let d = spawn(&dir, &["serve", "--config", "partdex.toml"]);
    let client = Client::connect(&p, T).unwrap();
    assert_eq!(ask(&client, 1), "tiny-synth-s1");
    drop(client);
    stop(d);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_config_is_refused_naming_the_key() {
    let dir = temp_dir("bad");
    for (text, key) in [
        ("max_pointz = 4096\n", "max_pointz"),
        ("max_points = \"many\"\n", "max_points"),
        ("wait = \"sometimes\"\n", "wait"),
    ] {
        std::fs::write(dir.join("bad.toml"), text).unwrap();
        for cmd in ["serve", "paths"] {
            let out = run(&dir, &[cmd, "--config", "bad.toml"]);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(1), "{cmd} {text}: {err}");
            assert!(err.contains("bad.toml") && err.contains(key), "{cmd} {text}: {err}");
        }
    }
    let out = run(&dir, &["serve", "--config", "missing.toml"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.toml"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The tiny fixture model with another `model_id` in its metadata.
fn renamed_model(id: &str) -> Vec<u8> {
    let bytes = std::fs::read(common::fixture("tiny-f32.safetensors")).unwrap();
    let (mut header, data) = common::split_safetensors(&bytes);
    header["__metadata__"]["model_id"] = serde_json::Value::String(id.into());
    common::join_safetensors(&header, &data)
}

/// Replace `path` as an operator should: write a new file, then rename it over the old one.
fn replace(path: &Path, bytes: &[u8]) {
    let tmp = path.with_extension("new");
    std::fs::write(&tmp, bytes).unwrap();
    std::fs::rename(&tmp, path).unwrap();
}

/// Wait (≤ 10 s) for a heartbeat that satisfies `ok`.
fn health_until(client: &Client, ok: impl Fn(&partdex::ipc::types::Health) -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(10) {
        if let Ok(Some(r)) = client.health(Duration::from_secs(1)) {
            if ok(&r.health) {
                return true;
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

/// A daemon serving from a temp dir's config whose model file a test may replace.
struct Reloadable {
    dir: PathBuf,
    prefix: String,
    model: PathBuf,
    daemon: Daemon,
    client: Client,
}

/// Start `serve --config` in a fresh temp dir (heartbeat 50 ms) and check its first answer.
fn reloadable(tag: &str) -> Reloadable {
    reloadable_with(tag, "")
}

/// [`reloadable`] with more config lines. Reloads follow each other at once here, so the
/// daemon's reload rate limit is off (`reload_interval_ms = 0`; tests/daemon_safety.rs checks
/// the default).
fn reloadable_with(tag: &str, extra: &str) -> Reloadable {
    let dir = temp_dir(tag);
    fill_data(&dir, ["model.safetensors", "bank.safetensors", "hand.safetensors"]);
    let p = prefix(tag);
    let config = format!(
        "data_dir = \"data\"\nweights = \"model.safetensors\"\nbank = \"bank.safetensors\"\n\
         hand = \"hand.safetensors\"\nprefix = \"{p}\"\nheartbeat_ms = 50\n\
         reload_interval_ms = 0\n{extra}"
    );
    std::fs::write(dir.join("partdex.toml"), config).unwrap();
    let model = dir.join("data/model.safetensors");
    let daemon = spawn(&dir, &["serve", "--config", "partdex.toml"]);
    let client = Client::connect(&p, T).unwrap();
    assert_eq!(ask(&client, 1), "tiny-synth-s1");
    Reloadable { dir, prefix: p, model, daemon, client }
}

/// Replace the model with its first half (not a valid file).
fn corrupt(model: &Path) {
    let mut bytes = std::fs::read(model).unwrap();
    bytes.truncate(bytes.len() / 2);
    replace(model, &bytes);
}

#[test]
fn sighup_reloads_the_model_and_a_bad_file_leaves_the_old_one_serving() {
    let _serial = serial();
    let Reloadable { dir, prefix: _, model, daemon: d, client } = reloadable("reload");

    // a corrupt model: the reload fails, the old engine answers, the health service says why
    corrupt(&model);
    signal(&d, "-HUP");
    assert!(
        health_until(&client, |h| read_str(&h.last_error).unwrap_or("").contains("reload failed")),
        "no reload error on the health service"
    );
    let h = client.health(T).unwrap().unwrap().health;
    assert!(h.errors >= 1 && read_str(&h.model_id).unwrap() == "tiny-synth-s1");
    for seed in 2..5 {
        assert_eq!(ask(&client, seed), "tiny-synth-s1");
    }

    // a valid model with another id: swapped in
    replace(&model, &renamed_model("tiny-reloaded"));
    signal(&d, "-HUP");
    assert!(
        health_until(&client, |h| read_str(&h.model_id).unwrap_or("") == "tiny-reloaded"),
        "the heartbeat never carried the new model id"
    );
    assert_eq!(ask(&client, 5), "tiny-reloaded");
    drop(client);
    stop(d);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_admin_service_reloads_and_reports_a_failed_reload() {
    let _serial = serial();
    let Reloadable { dir, prefix: p, model, daemon: d, client } = reloadable("admin");

    // a corrupt model: `partdex-infer reload` says why and exits 1; the old model answers
    corrupt(&model);
    let out = run(&dir, &["reload", "--prefix", &p]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("reload failed") && err.contains("model.safetensors"), "{err}");
    assert_eq!(ask(&client, 2), "tiny-synth-s1");

    // a valid model with another id: the answer names it, and the next reply comes from it
    replace(&model, &renamed_model("tiny-admin"));
    let out = run(&dir, &["reload", "--prefix", &p]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("serving tiny-admin"));
    assert_eq!(ask(&client, 3), "tiny-admin");
    // the library call is the same request
    assert_eq!(partdex::ipc::admin::request_reload(&p, None, T).unwrap(), "tiny-admin");
    // without --prefix, `reload --config` finds the daemon by the config's prefix
    let out = run(&dir, &["reload", "--config", "partdex.toml"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    drop(client);
    stop(d);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn reload_without_a_daemon_is_a_clear_error_at_once() {
    let dir = temp_dir("admin-none");
    let start = Instant::now();
    let out = run(&dir, &["reload", "--prefix", &prefix("admin-none"), "--timeout-ms", "60000"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no partdex daemon"), "{err}");
    assert!(start.elapsed() < Duration::from_secs(30), "it waited for the timeout");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_example_config_in_docs_is_a_valid_config() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/partdex.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    partdex::paths::DaemonConfig::parse(&text, &path).unwrap();
    // with its commented-out data_dir line switched on too
    let on = text.replace("# data_dir =", "data_dir =");
    assert_ne!(on, text);
    let c = partdex::paths::DaemonConfig::parse(&on, &path).unwrap();
    assert!(c.data_dir.is_some());
}

#[test]
fn requests_are_answered_while_a_reload_loads() {
    let _serial = serial();
    let Reloadable { dir, prefix: p, model: _, daemon: d, client } =
        reloadable_with("during", "threads = 1\n");
    // a model that takes a while to build (the paper preset's seeded init), and then does not
    // fit the fixture bank: the whole load runs, and fails at its end
    let config = std::fs::read_to_string(dir.join("partdex.toml")).unwrap();
    let slow = config.replace("weights = \"model.safetensors\"", "weights = \"synth:paper:0\"");
    // (the daemon keeps its one engine thread; the load gets the other core)
    std::fs::write(dir.join("partdex.toml"), slow).unwrap();
    let reload = {
        let p = p.clone();
        std::thread::spawn(move || partdex::ipc::admin::request_reload(&p, None, T))
    };
    let mut answered_meanwhile = 0;
    let mut seed = 10;
    while !reload.is_finished() {
        assert_eq!(ask(&client, seed), "tiny-synth-s1", "the old engine answers");
        answered_meanwhile += 1;
        seed += 1;
    }
    let outcome = reload.join().unwrap();
    let e = outcome.expect_err("the paper model cannot use the tiny bank");
    assert!(e.to_string().contains("reload failed") && e.to_string().contains("text_dim"), "{e}");
    // the serving thread did not stop for the load: many answers came while it ran
    eprintln!("{answered_meanwhile} answers while the reload loaded");
    assert!(answered_meanwhile >= 5, "only {answered_meanwhile} answers during the reload");
    assert_eq!(ask(&client, seed), "tiny-synth-s1");
    drop(client);
    stop(d);
    let _ = std::fs::remove_dir_all(&dir);
}
