//! The daemon against an adversarial client and a hostile environment, on the real
//! `partdex-infer` binary from other processes (docs/IPC.md, docs/INPUTS.md): a request is read
//! once (a client that rewrites its sent request gets the answer to what it sent or a
//! validation error, never `Ok` on values that fail validation); a forged category cannot
//! forge a log record, a status text or a heartbeat field; output errors never panic; `serve`
//! reads nothing from its working directory and refuses an IPC root it does not control; a
//! stopped daemon is reported as stopped, a dead one within a few liveness checks; deadlines
//! are kept (`Expired` is never computed, `Busy` comes early when the queue cannot meet one);
//! and the smaller refusals (unbounded config, non-files, a second daemon, reload rate).

mod common;

use std::io::Read;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::daemon::{default_files, prefix, serial, spawn_with, tiny_files, Daemon};
use iceoryx2::prelude::*;
use partdex::files::load_engine;
use partdex::ipc::types::{
    read_str, timing, GraspRequest, GraspResponse, Status, ERROR_BYTES, SCHEMA_VERSION,
};
use partdex::ipc::{Client, ClientError, IpcRoot, ServiceNames};
use partdex::ply::PointCloud;

const T: Duration = Duration::from_secs(60);
const BIN: &str = env!("CARGO_BIN_EXE_partdex-infer");

fn cloud(name: &str) -> PointCloud {
    partdex::ply::read_ply(&common::daemon::root().join("weights/objects").join(name))
        .expect("shipped object")
}

/// The mug, `use`, seed 11, 8 samples per part, unrefined: about 0.3–0.5 s in the engine on
/// the 2-core VM, far longer than the rewrite delays below.
fn heavy(r: &mut GraspRequest, pc: &PointCloud) {
    common::daemon::fill_unrefined(r, pc, "use", 11, 8);
}

fn tiny(r: &mut GraspRequest, req: &common::model::OwnedRequest, category: &str) {
    assert!(Client::fill_cloud(r, category, "use", &req.labels, &req.points, &req.mask));
    r.seed = 1;
    r.samples_per_part = 1;
}

/// A controller that keeps a pointer to the request it sent and writes into it `delay` after
/// sending, as a buggy or hostile client could: the shared segment stays mapped writable in
/// the client's process. Returns a copy of the answer.
fn send_then_rewrite(p: &str, pc: &PointCloud, delay: Duration, bad: f32) -> Box<GraspResponse> {
    let config = IpcRoot::resolve(None).and_then(|r| r.config()).expect("IPC root");
    let node = NodeBuilder::new().config(&config).create::<ipc::Service>().expect("node");
    let names = ServiceNames::new(p);
    let name = |n: &str| ServiceName::new(n).expect("service name");
    let grasp = node
        .service_builder(&name(&names.grasp))
        .request_response::<GraspRequest, GraspResponse>()
        .open()
        .expect("grasp service");
    let client = grasp.client_builder().create().expect("client port");
    let wake = node
        .service_builder(&name(&names.request_event))
        .event()
        .open()
        .expect("request event")
        .notifier_builder()
        .create()
        .expect("notifier");
    let loaned = client.loan_uninit().expect("loan");
    // SAFETY: placement_default initialises the whole loaned payload in place.
    let mut req = unsafe {
        let mut loaned = loaned;
        GraspRequest::placement_default(loaned.payload_mut().as_mut_ptr());
        loaned.assume_init()
    };
    req.schema_version = SCHEMA_VERSION;
    heavy(&mut req, pc);
    req.client_id = 0x5eed;
    req.request_id = 1;
    let n = req.n_points as usize;
    let sent: *mut GraspRequest = &mut *req;
    let pending = req.send().expect("send");
    let _ = wake.notify();
    std::thread::sleep(delay);
    for i in 0..n {
        // SAFETY: `sent` points into this process's mapping of the request's shared segment,
        // which lives as long as `pending`; writing a sent request is exactly the misuse this
        // test plays (the daemon only reads that memory). The writes are volatile so that they
        // are not dropped as dead stores.
        unsafe { std::ptr::addr_of_mut!((*sent).points[i]).write_volatile([bad; 3]) };
    }
    let start = Instant::now();
    loop {
        if let Some(r) = pending.receive().expect("receive") {
            let mut copy = common::zeroed::<GraspResponse>();
            // SAFETY: GraspResponse is plain old data; `r` is a whole, aligned response.
            unsafe { std::ptr::copy_nonoverlapping(&*r as *const GraspResponse, &mut *copy, 1) };
            return copy;
        }
        assert!(start.elapsed() < T, "no answer");
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn a_request_rewritten_after_sending_is_answered_for_what_was_sent_or_refused() {
    let _serial = serial();
    let files = default_files();
    let p = prefix("rewrite");
    let _d = spawn_with(&p, &files, &[]);
    let pc = cloud("mug.ply");
    // the answer to what was sent, from the in-process engine
    let mut eng = load_engine(&files).expect("engine");
    let mut want = eng.response();
    let obj = pc.object(None).expect("a sample object");
    let req = obj.request(
        "use",
        partdex::object::RequestParams {
            seed: 11,
            samples_per_part: 8,
            lambda: partdex::engine::request::DEFAULT_LAMBDA,
            min_part_points: partdex::engine::request::DEFAULT_MIN_PART_POINTS,
            refine: partdex::engine::RefineOptions::OFF,
            sampler: partdex::engine::SamplerOptions::PAPER,
        },
    );
    eng.infer(&req, &mut want).expect("in-process answer");
    let want_best = want.best_candidate().expect("a grasp").grasp;
    let _ready = Client::connect(&p, T).expect("daemon up");
    let mut outcomes = Vec::new();
    let delays = [0u64, 1, 5, 20, 60, 150, 300];
    // idle: the daemon takes the request at once; queued: another controller's request is being
    // computed, so the rewrite can come before the daemon's copy
    for (queued, (i, &ms)) in
        [false, true].into_iter().flat_map(|q| delays.iter().enumerate().map(move |d| (q, d)))
    {
        let blocker = queued.then(|| {
            let (p, pc) = (p.clone(), pc.clone());
            let t = std::thread::spawn(move || {
                let c = Client::connect(&p, T).expect("blocker");
                c.call(T, |r| heavy(r, &pc)).expect("blocker's answer");
            });
            std::thread::sleep(Duration::from_millis(60));
            t
        });
        let bad = [f32::NAN, f32::INFINITY, 1e30][i % 3];
        let r = send_then_rewrite(&p, &pc, Duration::from_millis(ms), bad);
        if let Some(t) = blocker {
            t.join().expect("blocker");
        }
        let status = Status::from_code(r.status);
        match status {
            Status::Ok => {
                let same =
                    r.best_grasp.iter().zip(&want_best).all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same, "{ms} ms: Ok, but not the answer to the request as sent");
            }
            Status::BadPoints => {}
            s => panic!("{ms} ms: {s:?} {}", read_str(&r.error).unwrap_or("?")),
        }
        let mode = if queued { "queued" } else { "idle" };
        outcomes.push(format!("{mode} {ms} ms ({bad:e}): {status:?}"));
    }
    eprintln!("rewrite outcomes: {}", outcomes.join("; "));
}

/// A daemon with `extra` arguments and stderr captured into a file at log `level`, for reading
/// its log after it stops.
fn spawn_logged(
    p: &str,
    files: &partdex::files::EngineFiles,
    log: &Path,
    extra: &[&str],
    level: &str,
) -> Daemon {
    let child = Command::new(BIN)
        .args(["serve", "--prefix", p, "--weights", &files.weights])
        .arg("--bank")
        .arg(&files.bank)
        .arg("--hand")
        .arg(&files.hand)
        .args(extra)
        .env("PARTDEX_LOG", level)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).expect("log file"))
        .spawn()
        .expect("serve");
    Daemon(child)
}

#[test]
fn a_forged_category_cannot_forge_a_log_record_a_status_or_a_heartbeat() {
    let _serial = serial();
    let dir = common::scratch_dir("forged");
    let log = dir.join("daemon.log");
    let p = prefix("forged");
    let d =
        spawn_logged(&p, &tiny_files(), &log, &["--threads", "2", "--heartbeat-ms", "100"], "info");
    let client = Client::connect(&p, T).expect("connect");
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let forged = "x\nERROR forged\u{1b}[2J\r\u{85}";
    let r = client.call_raw(T, |r| tiny(r, &req, forged)).expect("answer");
    assert_eq!(Status::from_code(r.status), Status::UnknownLabel);
    let text = read_str(&r.error).expect("error text").to_string();
    assert!(!text.chars().any(partdex::escape::needs_escape), "{text:?}");
    assert!(text.contains("x\\nERROR forged\\u{1b}[2J\\r\\u{85}"), "{text:?}");
    drop(r);
    let start = Instant::now();
    let hb = loop {
        let h = client.health(T).expect("health").expect("a heartbeat");
        if h.health.errors > 0 {
            break h.health;
        }
        assert!(start.elapsed() < T, "the error never reached the heartbeat");
        std::thread::sleep(Duration::from_millis(20));
    };
    let last: &[u8; ERROR_BYTES] = &hb.last_error;
    let last = read_str(last).expect("last_error");
    assert!(!last.chars().any(partdex::escape::needs_escape), "{last:?}");
    assert!(last.contains("forged"), "{last:?}");
    drop(client);
    drop(d);
    let mut bytes = Vec::new();
    std::fs::File::open(&log).expect("log").read_to_end(&mut bytes).expect("read log");
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.contains("ERROR forged"), "the refusal was not logged: {text}");
    assert!(!bytes.contains(&0x1b), "raw ESC in the log");
    for line in text.lines() {
        // every record starts with its timestamp; a forged one would start with "ERROR forged"
        assert!(line.starts_with("20"), "a line that is not a record: {line:?}");
    }
}

/// `partdex-infer ARGS` with the tiny model, its stdout `out`.
fn cli(args: &[&str], out: Stdio) -> Child {
    let f = tiny_files();
    let mut c = Command::new(BIN);
    c.current_dir(common::daemon::root()).args(args);
    if args[0] == "once" {
        c.args(["--weights", &f.weights]).arg("--bank").arg(&f.bank).arg("--hand").arg(&f.hand);
    }
    c.env("PARTDEX_LOG", "warn").stdout(out).stderr(Stdio::piped()).spawn().expect("cli")
}

#[test]
fn output_errors_never_panic_a_closed_pipe_is_quiet_a_full_disk_an_error() {
    let commands: [&[&str]; 4] = [
        &["once", "weights/objects/mug.ply", "--task", "use", "--samples", "1"],
        &["inspect", "weights/hand-standin-right.safetensors"],
        &["paths"],
        &["ipc-layout", "--python"],
    ];
    for args in commands {
        // stdout closed before anything is written (`| head -c 0`)
        let (reader, writer) = std::io::pipe().expect("pipe");
        drop(reader);
        let out = cli(args, Stdio::from(writer)).wait_with_output().expect("run");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?} with a closed pipe: {err}");
        assert!(!err.contains("panicked") && !err.contains("error"), "{args:?}: {err}");
        // a full disk
        let full = std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full");
        let out = cli(args, Stdio::from(full)).wait_with_output().expect("run");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?} to /dev/full: {err}");
        assert!(err.contains("error: cannot write the output"), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// Wait up to 60 s for `child` to exit; its status code and stderr.
fn exit_of(mut child: Child) -> (Option<i32>, String) {
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        assert!(start.elapsed() < T, "did not exit");
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    (status.code(), err)
}

fn serve_in(dir: &Path, args: &[&str]) -> Child {
    Command::new(BIN)
        .current_dir(dir)
        .arg("serve")
        .args(args)
        .env_remove("PARTDEX_DATA")
        .env_remove("PARTDEX_CONFIG")
        .env_remove("PARTDEX_IPC_ROOT")
        .env("PARTDEX_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("serve")
}

#[test]
fn serve_reads_nothing_from_its_working_directory() {
    let _serial = serial();
    let dir = common::scratch_dir("cwd");
    // iceoryx2 on its own would read ./config/iceoryx2.toml and keep its files where it says
    let evil = std::env::temp_dir().join(format!("partdex-evil-root-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&evil);
    std::fs::create_dir_all(dir.join("config")).expect("mkdir");
    let toml = format!("[global]\nroot-path = \"{}/\"\n", evil.display());
    std::fs::write(dir.join("config/iceoryx2.toml"), toml).expect("write");
    // and `weights/` here with garbage under every default name
    std::fs::create_dir_all(dir.join("weights")).expect("mkdir");
    for f in [
        partdex::paths::DEFAULT_WEIGHTS_FILE,
        partdex::paths::DEFAULT_BANK_FILE,
        partdex::paths::DEFAULT_HAND_FILE,
    ] {
        std::fs::write(dir.join("weights").join(f), b"not a model").expect("write");
    }
    let p = prefix("cwd");
    let d = Daemon(serve_in(&dir, &["--prefix", &p, "--threads", "2"]));
    let client = Client::connect(&p, T).expect("the daemon serves the build's files");
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let pc = cloud("mug.ply");
    let r = client
        .call(T, |r| {
            heavy(r, &pc);
            r.samples_per_part = 1;
        })
        .expect("answer");
    assert_eq!(read_str(&r.model_id), Ok(partdex::files::DEFAULT_MODEL_ID));
    drop((r, req, client, d));
    assert!(!evil.exists(), "serve used ./config/iceoryx2.toml ({} exists)", evil.display());
}

#[test]
fn serve_refuses_an_ipc_root_it_does_not_control() {
    let dir = common::scratch_dir("root");
    let f = tiny_files();
    let base = ["--weights", &f.weights, "--bank", f.bank.to_str().expect("utf-8")];
    let hand = ["--hand", f.hand.to_str().expect("utf-8")];
    let open = dir.join("open");
    std::fs::create_dir_all(&open).expect("mkdir");
    let chmod = |p: &Path, m: &str| {
        assert!(Command::new("chmod").arg(m).arg(p).status().expect("chmod").success())
    };
    chmod(&open, "777");
    let root = ["--ipc-root", open.to_str().expect("utf-8")];
    let (code, err) = exit_of(serve_in(&dir, &[&base[..], &hand, &root].concat()));
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("lets group or others write it (chmod 700)"), "{err}");
    let link = dir.join("link");
    chmod(&open, "700");
    std::os::unix::fs::symlink(&open, &link).expect("symlink");
    let root = ["--ipc-root", link.to_str().expect("utf-8")];
    let (code, err) = exit_of(serve_in(&dir, &[&base[..], &hand, &root].concat()));
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("is not a directory (symlinks are refused)"), "{err}");
    if partdex::ipc::root::uid() == 0 {
        // another user's directory (as root: hand it to nobody)
        let theirs = dir.join("theirs");
        std::fs::create_dir_all(&theirs).expect("mkdir");
        chmod(&theirs, "700");
        assert!(Command::new("chown").arg("65534").arg(&theirs).status().expect("chown").success());
        let root = ["--ipc-root", theirs.to_str().expect("utf-8")];
        let (code, err) = exit_of(serve_in(&dir, &[&base[..], &hand, &root].concat()));
        assert_eq!(code, Some(1), "{err}");
        assert!(err.contains("owned by uid 65534"), "{err}");
    }
    // a fresh root is created private
    let fresh = dir.join("fresh/ipc");
    let p = prefix("fresh-root");
    let root = ["--ipc-root", fresh.to_str().expect("utf-8"), "--prefix", &p];
    let d = Daemon(serve_in(&dir, &[&base[..], &hand, &root].concat()));
    let start = Instant::now();
    while !fresh.join("nodes").exists() {
        assert!(start.elapsed() < T, "the daemon never used its root");
        std::thread::sleep(Duration::from_millis(20));
    }
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&fresh).expect("root").permissions().mode() & 0o777;
    assert_eq!(mode, 0o700);
    drop(d);
}

#[test]
fn a_stopped_daemon_is_reported_to_new_and_waiting_clients() {
    let _serial = serial();
    let p = prefix("sigstop");
    let d = spawn_with(&p, &tiny_files(), &["--heartbeat-ms", "100"]);
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let early = Client::connect(&p, T).expect("connect");
    early.call(T, |r| tiny(r, &req, "mug")).expect("answer");
    early.health(T).expect("health").expect("a heartbeat before the stop");
    let pid = d.0.id().to_string();
    let kill = |sig: &str| {
        assert!(Command::new("kill").args([sig, &pid]).status().expect("kill").success())
    };
    kill("-STOP");
    // a client connecting now has never had a heartbeat
    let late = Client::connect(&p, T).expect("connect to a stopped daemon");
    let t0 = Instant::now();
    let r = late.call_raw(T, |r| tiny(r, &req, "mug"));
    let waited = t0.elapsed();
    assert!(matches!(r, Err(ClientError::DaemonStopped { .. })), "{r:?}");
    assert!(waited < Duration::from_secs(10), "{waited:?}");
    let h = late.health(Duration::from_millis(300));
    assert!(matches!(h, Err(ClientError::DaemonStopped { .. })), "{h:?}");
    // one that had heartbeats gets the last one, with its age
    std::thread::sleep(Duration::from_millis(400));
    let h = early.health(Duration::from_millis(300)).expect("health").expect("the last one");
    assert!(h.alive && h.stale() && h.age >= Duration::from_millis(300), "{h:?}");
    eprintln!("stopped daemon: a new client's call answered DaemonStopped after {waited:?}");
    kill("-CONT");
    drop(late);
    early.call(T, |r| tiny(r, &req, "mug")).expect("answered again after SIGCONT");
}

#[test]
fn a_daemon_killed_right_after_the_send_is_noticed_at_once() {
    let _serial = serial();
    let pc = cloud("mug.ply");
    let mut measured = Vec::new();
    for after_ms in [0u64, 1, 5, 20, 50, 120] {
        let p = prefix(&format!("kill-{after_ms}"));
        let mut d = spawn_with(&p, &default_files(), &[]);
        let client = Client::connect(&p, T).expect("connect");
        let pid = d.0.id();
        let killer = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(after_ms));
            let _ = Command::new("kill").args(["-KILL", &pid.to_string()]).status();
            Instant::now()
        });
        let r = client.call_raw(T, |r| heavy(r, &pc));
        let noticed = Instant::now();
        let killed = killer.join().expect("killer");
        let _ = d.0.wait();
        match r {
            Err(ClientError::DaemonGone) => {
                let after = noticed.saturating_duration_since(killed);
                assert!(after < Duration::from_secs(5), "{after_ms} ms: noticed after {after:?}");
                measured.push(format!("{after_ms} ms: {} ms", after.as_millis()));
            }
            Ok(_) => measured.push(format!("{after_ms} ms: answered before the kill")),
            other => panic!("{after_ms} ms: {other:?}"),
        }
    }
    eprintln!("kill after the send -> DaemonGone: {}", measured.join("; "));
}

#[test]
fn deadlines_expired_requests_are_never_computed_and_busy_comes_early() {
    let _serial = serial();
    let p = prefix("deadline");
    let _d = spawn_with(&p, &default_files(), &[]);
    let pc = std::sync::Arc::new(cloud("mug.ply"));
    let client = Client::connect(&p, T).expect("connect");
    // a deadline in the past: Expired, nothing computed
    let r = client
        .call_raw(T, |r| {
            heavy(r, &pc);
            r.deadline_us = 1;
        })
        .expect("answer");
    assert_eq!(Status::from_code(r.status), Status::Expired);
    assert_eq!(r.timings_us[timing::ENGINE_TOTAL], 0);
    drop(r);
    // two answers teach the daemon what the request costs (and this test: C's deadline is
    // 1.5 of them, so that it cannot wait for A and B on a machine of any speed)
    let mut cost_us = 0u32;
    for _ in 0..2 {
        let r = client.call(T, |r| heavy(r, &pc)).expect("answer");
        cost_us = cost_us.max(r.timings_us[timing::ENGINE_TOTAL]);
    }
    let c_deadline_ms = (1.5 * cost_us as f64 / 1e3).max(20.0) as u64;
    // A and B without deadlines, then C with one that cannot wait for both
    let send = |delay_ms: u64, deadline_ms: u64| {
        let (p, pc) = (p.clone(), pc.clone());
        std::thread::spawn(move || {
            let c = Client::connect(&p, T).expect("connect");
            std::thread::sleep(Duration::from_millis(delay_ms));
            let r = c
                .call_raw(T, |r| {
                    heavy(r, &pc);
                    if deadline_ms > 0 {
                        r.set_deadline_after(Duration::from_millis(deadline_ms));
                    }
                })
                .expect("answer");
            (Status::from_code(r.status), r.timings_us[timing::ENGINE_TOTAL])
        })
    };
    // B and C arrive while A computes (a quarter and a half of its cost after it)
    let cost_ms = (cost_us as u64 / 1000).max(8);
    let a = send(0, 0);
    let b = send(cost_ms / 4, 0);
    let c = send(cost_ms / 2, c_deadline_ms);
    let (a, b, c) = (a.join().expect("a"), b.join().expect("b"), c.join().expect("c"));
    assert_eq!((a.0, b.0), (Status::Ok, Status::Ok));
    assert!(matches!(c.0, Status::Busy | Status::Expired), "{c:?}");
    assert_eq!(c.1, 0, "C was computed");
    let h = client.health(T).expect("health").expect("heartbeat").health;
    eprintln!("deadline: C answered {:?}; heartbeat busy {} expired {}", c.0, h.busy, h.expired);
    assert!(h.expired >= 1);
}

#[test]
fn a_second_daemon_on_a_live_prefix_names_the_first() {
    let _serial = serial();
    let p = prefix("second");
    let first = spawn_with(&p, &tiny_files(), &[]);
    let _c = Client::connect(&p, T).expect("first serves");
    let f = tiny_files();
    let dir = common::daemon::root();
    let (code, err) = exit_of(serve_in(
        dir,
        &[
            "--prefix",
            &p,
            "--weights",
            &f.weights,
            "--bank",
            f.bank.to_str().expect("utf-8"),
            "--hand",
            f.hand.to_str().expect("utf-8"),
        ],
    ));
    assert_eq!(code, Some(1), "{err}");
    let want = format!("a daemon already serves prefix `{p}` (pid {})", first.0.id());
    assert!(err.contains(&want), "{err}");
}

#[test]
fn configs_models_and_banks_that_are_no_files_are_named_as_such() {
    let dir = common::scratch_dir("nofile");
    let f = tiny_files();
    let (bank, hand) = (f.bank.to_str().expect("utf-8"), f.hand.to_str().expect("utf-8"));
    let cases: [(&[&str], &str); 4] = [
        (
            &["--config", "/dev/zero"],
            "config file /dev/zero: is not a regular file (a character device)",
        ),
        (
            &["--weights", "/dev/null", "--bank", bank, "--hand", hand],
            "/dev/null: is not a regular file (a character device)",
        ),
        (
            &["--weights", &f.weights, "--bank", "/tmp", "--hand", hand],
            "/tmp: is not a regular file (a directory)",
        ),
        (
            &["--weights", &f.weights, "--bank", bank, "--hand", hand, "--config", "big.toml"],
            "is larger than 65536 bytes",
        ),
    ];
    std::fs::write(dir.join("big.toml"), "# pad\n".repeat(20_000)).expect("write");
    // a FIFO is refused at once (opening one for reading would wait for a writer)
    let fifo = dir.join("fifo.toml");
    assert!(Command::new("mkfifo").arg(&fifo).status().expect("mkfifo").success());
    let fifo_args = ["--config", fifo.to_str().expect("utf-8")];
    let (code, err) = exit_of(serve_in(&dir, &fifo_args));
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("is not a regular file (a FIFO)"), "{err}");
    for (args, want) in cases {
        let (code, err) = exit_of(serve_in(&dir, args));
        assert_eq!(code, Some(1), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("not found"), "{args:?}: {err}");
    }
}

#[test]
fn more_threads_than_cores_are_warned_about_and_reloads_are_rate_limited() {
    let _serial = serial();
    let dir = common::scratch_dir("threads");
    let f = tiny_files();
    let p = prefix("threads");
    let log = dir.join("daemon.log");
    let d = spawn_logged(&p, &f, &log, &["--threads", "64"], "info");
    let _c = Client::connect(&p, T).expect("serves");
    let first = partdex::ipc::admin::request_reload(&p, None, T);
    assert!(first.is_ok(), "{first:?}");
    let second = partdex::ipc::admin::request_reload(&p, None, T);
    let text = format!("{second:?}");
    assert!(text.contains("ask again in"), "a reload right after a reload: {text}");
    // a SIGHUP within the interval is not lost: it reloads once the interval has passed
    let pid = d.0.id().to_string();
    assert!(Command::new("kill").args(["-HUP", &pid]).status().expect("kill").success());
    let start = Instant::now();
    let reloads = |log: &Path| {
        std::fs::read_to_string(log).unwrap_or_default().matches("reloaded; serving").count()
    };
    while reloads(&log) < 2 {
        assert!(start.elapsed() < T, "the deferred SIGHUP never reloaded");
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(d);
    let log = std::fs::read_to_string(&log).expect("log");
    assert!(log.contains("more worker threads than cores"), "{log}");
    assert!(log.contains("reload signal deferred"), "{log}");
}
