//! The daemon under faults and load, against the real `partdex-infer serve` binary and real
//! client processes (docs/IPC.md): a client that abandons its request (timeout, clean exit,
//! SIGKILL) never makes another client receive its answer; requests are answered first come,
//! first served across clients, with `Busy` beyond the queue; a dead daemon is reported as
//! `DaemonGone` before, during and after a request, and its heartbeat reads stale; the client
//! limit is what docs/IPC.md says.

mod common;

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use common::daemon::{default_files, prefix, serial, spawn, spawn_with, tiny_files};
use partdex::files::load_engine;
use partdex::ipc::types::{timing, GraspRequest, Status};
use partdex::ipc::{Client, ClientError};
use partdex::ply::PointCloud;

const T: Duration = Duration::from_secs(60);

fn cloud(name: &str) -> PointCloud {
    partdex::ply::read_ply(&common::daemon::root().join("weights/objects").join(name))
        .expect("shipped object")
}

use common::daemon::fill_unrefined as fill;

/// Fill `r` with the tiny fixture's request (mug, use) under `seed`, `samples` per part.
fn tiny(r: &mut GraspRequest, req: &common::model::OwnedRequest, seed: u64, samples: u32) {
    assert!(Client::fill_cloud(r, "mug", "use", &req.labels, &req.points, &req.mask));
    r.seed = seed;
    r.samples_per_part = samples;
}

/// A slow request (≈ 0.25–0.5 s in the engine on the 2-core development VM: 4 parts × 8
/// samples of the shipped model), far longer than the 30–50 ms after which the fault tests
/// abandon it or kill the daemon.
fn heavy(r: &mut GraspRequest) {
    fill(r, &cloud("mug.ply"), "use", 11, 8);
}

/// Waits (up to 60 s, against a hang) for a heartbeat of the daemon at `p`, sent after
/// `since_us` (Unix µs: the health service keeps its last sample for new subscribers, which
/// may be a previous round's), that reports a request being computed (`working_ms` > 0) and
/// one waiting (`queued` ≥ 1): then the blockers' requests are in.
fn wait_until_working(p: &str, since_us: u64) {
    let c = Client::connect(p, T).expect("watcher connect");
    let start = Instant::now();
    loop {
        let hb = c.health(Duration::from_secs(5)).expect("health");
        if hb.is_some_and(|h| {
            h.health.sent_unix_us > since_us && h.health.working_ms > 0 && h.health.queued >= 1
        }) {
            return;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "the blockers' requests never started");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Child process of `abandoned_requests_never_reach_another_client`: connects, reports, waits
/// for "go" on stdin, then abandons its request as `PARTDEX_ABANDON` says.
#[test]
fn abandoning_client_helper() {
    let (Ok(p), Ok(mode)) =
        (std::env::var("PARTDEX_ABANDON_PREFIX"), std::env::var("PARTDEX_ABANDON"))
    else {
        return;
    };
    let client = Client::connect(&p, T).expect("child connect");
    println!("connected");
    let mut line = String::new();
    let mut stdin = BufReader::new(std::io::stdin());
    let _ = stdin.read_line(&mut line);
    match mode.as_str() {
        "kill" => {
            println!("sending");
            let _ = client.call(T, heavy);
            println!("answered (not killed in time)");
        }
        _ => {
            match client.call(Duration::from_millis(30), heavy) {
                Err(ClientError::Timeout(_)) => println!("abandoned"),
                other => println!("unexpected {other:?}"),
            }
            if mode == "timeout" {
                // stay connected until the parent closes stdin
                let _ = stdin.read_line(&mut line);
            }
        }
    }
}

#[test]
fn abandoned_requests_never_reach_another_client() {
    let _serial = serial();
    let files = default_files();
    let p = prefix("abandon");
    let _d = spawn(&p, &files);
    let mut eng = load_engine(&files).expect("in-process engine");
    let mut resp = eng.response();
    let pen = cloud("pen.ply");
    let mut discarded = 0;
    for queued in [false, true] {
        for mode in std::env::var("PARTDEX_TEST_MODES")
            .unwrap_or_else(|_| "timeout exit kill".into())
            .split(' ')
        {
            let mut child = Command::new(std::env::current_exe().expect("test binary"))
                .args(["--exact", "abandoning_client_helper", "--nocapture", "--test-threads", "1"])
                .env("PARTDEX_ABANDON_PREFIX", &p)
                .env("PARTDEX_ABANDON", mode)
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .spawn()
                .expect("start the abandoning client");
            let mut out = BufReader::new(child.stdout.take().expect("child stdout"));
            let mut line = String::new();
            while !line.contains("connected") {
                line.clear();
                assert!(out.read_line(&mut line).expect("child output") > 0, "child died");
            }
            // queued: two other controllers send slow requests back to back, so one of theirs
            // is computed and another waits whenever the abandoned request arrives, and the
            // abandoned request waits in the queue; otherwise it is the one being computed
            let stop = Arc::new(AtomicBool::new(false));
            let since_us = partdex::ipc::heartbeat::unix_us();
            let blockers: Vec<_> = (0..if queued { 2 } else { 0 })
                .map(|_| {
                    let (p, stop) = (p.clone(), stop.clone());
                    std::thread::spawn(move || {
                        let c = Client::connect(&p, T).expect("blocker connect");
                        let mut answered = 0;
                        while !stop.load(Ordering::Relaxed) {
                            let e = c.call(T, heavy).map(|r| r.best_e).expect("blocker answered");
                            assert!(e.is_finite());
                            answered += 1;
                        }
                        answered
                    })
                })
                .collect();
            if queued {
                wait_until_working(&p, since_us);
            }
            let mut stdin = child.stdin.take().expect("child stdin");
            writeln!(stdin, "go").expect("tell the child to go");
            line.clear();
            out.read_line(&mut line).expect("child output");
            match mode {
                "kill" => {
                    assert!(line.contains("sending"), "{mode}: child said {line:?}");
                    std::thread::sleep(Duration::from_millis(30));
                    child.kill().expect("SIGKILL the child");
                    child.wait().expect("reap the child");
                }
                "exit" => {
                    assert!(line.contains("abandoned"), "{mode}: child said {line:?}");
                    assert!(child.wait().expect("child exit").success());
                }
                _ => assert!(line.contains("abandoned"), "{mode}: child said {line:?}"),
            }
            // B: a new controller asks for another object right away
            let b = Client::connect(&p, T).expect("B connect");
            let reply = b.call(T, |r| fill(r, &pen, "hold", 7, 1)).expect("B answered");
            assert_eq!((reply.client_id, reply.request_id), (b.client_id(), 1));
            let labels: Vec<&str> = pen.part_labels.iter().map(String::as_str).collect();
            let mask = pen.part_mask.clone().unwrap_or_default();
            let req = partdex::engine::Request {
                seed: 7,
                samples_per_part: 1,
                lambda: partdex::engine::request::DEFAULT_LAMBDA,
                min_part_points: partdex::engine::request::DEFAULT_MIN_PART_POINTS,
                category: "pen",
                task: "hold",
                part_labels: &labels,
                points: &pen.points,
                part_mask: &mask,
                refine: partdex::engine::RefineOptions::OFF,
                sampler: partdex::engine::SamplerOptions::PAPER,
            };
            eng.infer(&req, &mut resp).expect("in-process answer");
            let best = resp.best_candidate().expect("a best candidate");
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&reply.best_grasp),
                bits(&best.grasp),
                "{mode} (queued {queued}): B received a grasp that is not for its own request"
            );
            assert_eq!(reply.n_candidates as usize, resp.candidates.len());
            discarded += b.discarded_replies();
            eprintln!(
                "{mode:>7} queued={queued}: B got its own answer; discarded {} foreign replies, \
                 resent {}",
                b.discarded_replies(),
                b.resent_requests()
            );
            drop(stdin);
            let _ = child.kill();
            let _ = child.wait();
            stop.store(true, Ordering::Relaxed);
            for t in blockers {
                assert!(t.join().expect("blocker thread") >= 1);
            }
        }
    }
    eprintln!("foreign replies discarded in all: {discarded}");
    // a gone client's answer did reach a new client at least once (A's request was being
    // computed when B took A's connection), and was refused there
    assert!(discarded >= 1, "the reply filter was never exercised");
    // the daemon dropped what it could see was abandoned (A exited or was killed while its
    // request waited behind the slow one)
    let c = Client::connect(&p, T).expect("connect");
    let start = Instant::now();
    let h = loop {
        let h = c.health(Duration::from_secs(5)).expect("health").expect("a heartbeat").health;
        if h.abandoned >= 1 || start.elapsed() > Duration::from_secs(5) {
            break h;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    eprintln!("daemon: served {}, abandoned {}", h.served, h.abandoned);
    assert!(h.abandoned >= 1, "no abandoned request was dropped: {h:?}");
}

#[test]
fn requests_are_answered_first_come_first_served_across_clients() {
    let _serial = serial();
    let p = prefix("fair");
    let _d = spawn(&p, &tiny_files());
    const CLIENTS: usize = 8;
    const REQUESTS: usize = 100;
    let req = std::sync::Arc::new(common::model::OwnedRequest::from_fixture("tiny"));
    let start = std::sync::Arc::new(std::sync::Barrier::new(CLIENTS));
    let threads: Vec<_> = (0..CLIENTS)
        .map(|c| {
            let (p, req, start) = (p.clone(), req.clone(), start.clone());
            std::thread::spawn(move || {
                let client = Client::connect(&p, T).expect("connect");
                start.wait();
                let t0 = Instant::now();
                let mut seen = Vec::with_capacity(REQUESTS);
                for i in 0..REQUESTS {
                    let t = Instant::now();
                    let reply = client
                        .call(T, |r| tiny(r, &req, (c * 1000 + i) as u64, 2))
                        .expect("answered");
                    assert_eq!(reply.variant as usize, (c * 1000 + i) % 2);
                    seen.push((
                        reply.daemon_seq,
                        reply.queue_position,
                        t.elapsed(),
                        t0.elapsed(),
                        reply.timings_us[timing::ENGINE_TOTAL],
                    ));
                }
                seen
            })
        })
        .collect();
    let all: Vec<_> = threads.into_iter().map(|t| t.join().expect("client thread")).collect();
    let mut worst_first = Duration::ZERO;
    let mut worst_rtt = Duration::ZERO;
    let mut worst_engine = 0;
    for (c, seen) in all.iter().enumerate() {
        assert_eq!(seen.len(), REQUESTS);
        for (i, s) in seen.iter().enumerate() {
            // one request in flight per client: never more than the others ahead of it
            assert!(s.1 < CLIENTS as u32, "client {c} request {i}: {} ahead in the queue", s.1);
            if i > 0 {
                // between two answers to this client, every other client is answered at most
                // once, plus the one being worked on when its request arrived
                let gap = s.0 - seen[i - 1].0;
                assert!(gap <= CLIENTS as u64 + 1, "client {c} request {i}: waited {gap} answers");
            }
            worst_rtt = worst_rtt.max(s.2);
            worst_engine = worst_engine.max(s.4);
        }
        worst_first = worst_first.max(seen[0].3);
    }
    // every answer has its own sequence number
    let mut seqs: Vec<u64> = all.iter().flatten().map(|s| s.0).collect();
    seqs.sort_unstable();
    seqs.dedup();
    assert_eq!(seqs.len(), CLIENTS * REQUESTS);
    eprintln!(
        "{CLIENTS} clients x {REQUESTS}: worst first answer {worst_first:?}, worst round trip \
         {worst_rtt:?}, worst engine time {worst_engine} us"
    );
}

#[test]
fn a_full_queue_answers_busy_and_loses_nothing() {
    let _serial = serial();
    let p = prefix("busy");
    let _d = spawn_with(&p, &tiny_files(), &["--queue", "1"]);
    const CLIENTS: usize = 6;
    let req = std::sync::Arc::new(common::model::OwnedRequest::from_fixture("tiny"));
    let threads: Vec<_> = (0..CLIENTS)
        .map(|c| {
            let (p, req) = (p.clone(), req.clone());
            std::thread::spawn(move || {
                let client = Client::connect(&p, T).expect("connect");
                let (mut ok, mut busy) = (0, 0);
                for i in 0..30u64 {
                    let reply = client
                        .call_raw(T, |r| tiny(r, &req, c as u64 * 100 + i, 8))
                        .expect("every request is answered");
                    match Status::from_code(reply.status) {
                        Status::Ok => {
                            assert_eq!(reply.variant as u64, (c as u64 * 100 + i) % 2);
                            ok += 1
                        }
                        Status::Busy => {
                            assert_eq!(reply.n_candidates, 0);
                            assert!(partdex::ipc::types::read_str(&reply.error)
                                .unwrap_or("")
                                .contains("queue is full"));
                            busy += 1
                        }
                        s => panic!("unexpected status {s:?}"),
                    }
                }
                (ok, busy)
            })
        })
        .collect();
    let counts: Vec<(u32, u32)> = threads.into_iter().map(|t| t.join().expect("thread")).collect();
    let ok: u32 = counts.iter().map(|c| c.0).sum();
    let busy: u32 = counts.iter().map(|c| c.1).sum();
    eprintln!("queue 1, {CLIENTS} clients x 30: {ok} answered, {busy} busy");
    assert_eq!(ok + busy, CLIENTS as u32 * 30);
    assert!(ok > 0 && busy > 0, "with a queue of 1 and {CLIENTS} clients some must be busy");
    let c = Client::connect(&p, T).expect("connect");
    let h = c.health(Duration::from_secs(5)).expect("health").expect("a heartbeat").health;
    assert_eq!(h.queue_capacity, 1);
    // heartbeats lag; the busy count only grows
    assert!(h.busy <= busy as u64);
}

fn kill(d: &mut common::daemon::Daemon) {
    d.0.kill().expect("SIGKILL the daemon");
    d.0.wait().expect("reap the daemon");
}

#[test]
fn a_dead_daemon_is_noticed_before_during_and_after_a_request() {
    let _serial = serial();
    let files = default_files();
    let knife = cloud("knife.ply");
    for when in ["before", "during", "after"] {
        let p = prefix(&format!("dead-{when}"));
        let mut d = spawn(&p, &files);
        let client = Client::connect(&p, T).expect("connect");
        client.call(T, |r| fill(r, &knife, "use", 1, 1)).expect("a first answer");
        let report = client.health(Duration::from_secs(5)).expect("health").expect("beat");
        assert!(report.alive && !report.stale(), "{when}: {report:?}");
        let t0 = Instant::now();
        let outcome = match when {
            "before" => {
                kill(&mut d);
                client.call(T, heavy).map(|_| ())
            }
            "during" => std::thread::scope(|s| {
                let killer = s.spawn(|| {
                    std::thread::sleep(Duration::from_millis(50));
                    kill(&mut d);
                });
                let r = client.call(T, heavy).map(|_| ());
                let _ = killer.join();
                r
            }),
            _ => {
                client.call(T, |r| fill(r, &knife, "use", 2, 1)).expect("answered");
                kill(&mut d);
                let report = client.health(Duration::from_secs(5)).expect("health").expect("beat");
                assert!(
                    !report.alive && report.stale(),
                    "after: a dead daemon's heartbeat {report:?}"
                );
                client.call(T, heavy).map(|_| ())
            }
        };
        let waited = t0.elapsed();
        eprintln!("killed {when} a request: {outcome:?} after {waited:?}");
        assert!(matches!(outcome, Err(ClientError::DaemonGone)), "{when}: {outcome:?}");
        // a new controller right after the crash: always NoDaemon, never a raw iceoryx2 error
        for _ in 0..3 {
            match Client::connect(&p, Duration::from_millis(300)) {
                Err(ClientError::NoDaemon { .. }) => {}
                other => panic!("{when}: a new client after the crash got {other:?}"),
            }
        }
        // and a daemon started again serves the old prefix
        let _d2 = spawn(&p, &files);
        let c = Client::connect(&p, T).expect("connect to the new daemon");
        c.call(T, |r| fill(r, &knife, "use", 3, 1)).expect("the new daemon answers");
    }
}

#[test]
fn sixteen_clients_are_served_and_a_seventeenth_is_refused() {
    let _serial = serial();
    let p = prefix("capacity");
    let _d = spawn(&p, &tiny_files());
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let call = |c: &Client| c.call(T, |r| tiny(r, &req, 1, 1)).map(|r| r.n_candidates);
    let mut clients: Vec<Client> = (0..16)
        .map(|i| Client::connect(&p, T).unwrap_or_else(|e| panic!("client {i}: {e}")))
        .collect();
    for (i, c) in clients.iter().enumerate() {
        assert_eq!(call(c).unwrap_or_else(|e| panic!("client {i}: {e}")), 3);
    }
    match Client::connect(&p, T) {
        Err(ClientError::TooManyClients { .. }) => {}
        other => panic!("a 17th client got {other:?}"),
    }
    // a place that is given back can be taken again
    clients.pop();
    let c = Client::connect(&p, T).expect("a client in the freed place");
    assert_eq!(call(&c).expect("answered"), 3);
    let h = c.health(Duration::from_secs(5)).expect("health").expect("a heartbeat").health;
    assert_eq!(h.max_clients, 16);
}

#[test]
fn a_stopped_daemon_reads_alive_but_stale_and_fresh_again_when_resumed() {
    let _serial = serial();
    let p = prefix("stopped");
    let d = spawn_with(&p, &tiny_files(), &["--heartbeat-ms", "100"]);
    let client = Client::connect(&p, T).expect("connect");
    let fresh = client.health(Duration::from_secs(5)).expect("health").expect("a heartbeat");
    assert!(fresh.alive && !fresh.stale(), "{fresh:?}");
    let pid = d.0.id().to_string();
    assert!(Command::new("kill").args(["-STOP", &pid]).status().expect("kill").success());
    // a hung daemon: its process lives, its heartbeat ages past 3 periods (300 ms)
    std::thread::sleep(Duration::from_millis(600));
    let hung = client.health(Duration::from_secs(1)).expect("health").expect("a heartbeat");
    assert!(hung.alive && hung.stale(), "{hung:?}");
    assert!(hung.age >= Duration::from_millis(300), "{hung:?}");
    // a call meanwhile is told the daemon is stopped (alive, not answering) at once, rather
    // than waiting out its timeout or reading as gone (docs/IPC.md, "Liveness")
    let t0 = Instant::now();
    let r = client.call_raw(Duration::from_secs(30), |r| r.n_points = 0);
    assert!(matches!(r, Err(ClientError::DaemonStopped { .. })), "{r:?}");
    assert!(t0.elapsed() < Duration::from_secs(10), "waited {:?}", t0.elapsed());
    eprintln!("stopped daemon reported after {:?}", t0.elapsed());
    assert!(Command::new("kill").args(["-CONT", &pid]).status().expect("kill").success());
    let start = Instant::now();
    loop {
        let h = client.health(Duration::from_secs(1)).expect("health").expect("a heartbeat");
        if !h.stale() {
            break;
        }
        assert!(start.elapsed() < T, "the heartbeat never became fresh again: {h:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn sigterm_stops_the_daemon_under_sustained_load() {
    let _serial = serial();
    let p = prefix("term-load");
    let mut d = spawn(&p, &tiny_files());
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let req = std::sync::Arc::new(common::model::OwnedRequest::from_fixture("tiny"));
    let answered = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let threads: Vec<_> = (0..6)
        .map(|c| {
            let (p, stop, req, answered) = (p.clone(), stop.clone(), req.clone(), answered.clone());
            std::thread::spawn(move || {
                let client = Client::connect(&p, T).expect("connect");
                let mut i = 0u64;
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    let r =
                        client.call(Duration::from_secs(10), |r| tiny(r, &req, c * 10_000 + i, 8));
                    match r {
                        Ok(_) => {
                            answered.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        }
                        Err(ClientError::DaemonGone) => break,
                        Err(e) => panic!("client {c}: {e}"),
                    }
                    i += 1;
                }
            })
        })
        .collect();
    // let the queue fill and stay full
    while answered.load(std::sync::atomic::Ordering::Relaxed) < 50 {
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = d.0.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().expect("kill").success());
    let start = Instant::now();
    let status = loop {
        if let Some(s) = d.0.try_wait().expect("try_wait") {
            break s;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "the daemon ignored SIGTERM under load");
        std::thread::sleep(Duration::from_millis(20));
    };
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    assert!(status.success(), "exit status {status:?}");
    for t in threads {
        t.join().expect("client thread");
    }
}

#[test]
fn the_heartbeat_keeps_its_period_during_a_long_request() {
    let _serial = serial();
    let p = prefix("beat-long");
    let _d = spawn_with(&p, &default_files(), &["--heartbeat-ms", "40"]);
    let monitor = Client::connect(&p, T).expect("monitor connect");
    let go = std::sync::Barrier::new(2);
    std::thread::scope(|s| {
        let worker = s.spawn(|| {
            let client = Client::connect(&p, T).expect("connect");
            go.wait();
            client.call(T, heavy).map(|r| r.timings_us[timing::ENGINE_TOTAL])
        });
        go.wait();
        // well inside the 0.25-0.5 s request: the heartbeat is fresh and says it is working
        std::thread::sleep(Duration::from_millis(120));
        let mid = monitor.health(Duration::from_secs(1)).expect("health").expect("a heartbeat");
        let engine_us = worker.join().expect("worker").expect("answered");
        eprintln!("mid-request: {mid:?}; request took {engine_us} us in the engine");
        if engine_us > 200_000 {
            assert!(mid.alive && !mid.stale(), "{mid:?}");
            assert!(mid.health.working_ms > 0, "the heartbeat did not see the request: {mid:?}");
        }
    });
    // idle again: working_ms back to 0
    let start = Instant::now();
    loop {
        let h = monitor.health(Duration::from_secs(1)).expect("health").expect("a heartbeat");
        if h.health.working_ms == 0 && h.health.served >= 1 {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(10), "still working: {h:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Seed that makes the fault-injection hook panic.
const PANIC_SEED: u64 = 0xdead;

fn panic_on_seed(r: &GraspRequest) {
    if r.seed == PANIC_SEED {
        panic!("injected fault for seed {PANIC_SEED:#x}");
    }
}

/// The daemon's own loop (`ipc::server::serve`) on a thread of this process, over the tiny
/// engine with the given fault hooks, for `max_requests` answers.
fn serve_with_faults(
    p: &str,
    max_requests: u64,
    before_work: Option<fn(&GraspRequest)>,
    job_fault: Option<partdex::engine::JobFault>,
) -> std::thread::JoinHandle<
    Result<partdex::ipc::server::ServeStats, partdex::ipc::server::ServeError>,
> {
    let p = p.to_string();
    std::thread::spawn(move || {
        let mut engine = common::model::engine("tiny", 2);
        engine.inject_job_fault(job_fault);
        let opts = partdex::ipc::server::ServeOptions {
            prefix: p,
            max_requests: Some(max_requests),
            before_work,
            ..Default::default()
        };
        partdex::ipc::server::serve(&mut engine, &opts)
    })
}

#[test]
fn a_panic_while_answering_is_answered_internal_and_the_daemon_serves_on() {
    let _serial = serial();
    // the daemon's own loop (`ipc::server::serve`) on a thread of this process, with a hook
    // that panics on purpose for one seed: what the binary does for a bug in the engine
    let p = prefix("panic");
    let server = serve_with_faults(&p, 3, Some(panic_on_seed), None);
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let client = Client::connect(&p, T).expect("connect");
    let ask = |seed: u64| {
        client
            .call_raw(T, |r| tiny(r, &req, seed, 1))
            .map(|r| (Status::from_code(r.status), r.n_candidates))
            .expect("an answer")
    };
    assert_eq!(ask(1), (Status::Ok, 3));
    assert_eq!(ask(PANIC_SEED), (Status::Internal, 0));
    assert_eq!(ask(2), (Status::Ok, 3), "the daemon must keep serving after a panic");
    let stats = server.join().expect("serve thread").expect("serve");
    assert_eq!((stats.served, stats.errors), (3, 1));
}

/// Panics in an encoder job that runs on a pool worker thread, for [`PANIC_SEED`] only.
fn panic_in_a_worker_job(seed: u64, job: usize) {
    let on_worker = std::thread::current().name().is_some_and(|n| n.starts_with("partdex-worker"));
    if seed == PANIC_SEED && on_worker {
        panic!("injected fault in encoder job {job} on a worker thread");
    }
}

#[test]
fn a_panic_inside_a_pool_job_is_answered_internal_and_the_daemon_serves_on() {
    let _serial = serial();
    // the panic happens on a worker thread of the engine's pool, in the middle of a request:
    // the pool hands it to the serving thread, which answers Internal
    let p = prefix("poolpanic");
    let server = serve_with_faults(&p, 4, None, Some(panic_in_a_worker_job));
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let client = Client::connect(&p, T).expect("connect");
    let ask = |seed: u64| {
        client
            .call_raw(T, |r| tiny(r, &req, seed, 1))
            .map(|r| (Status::from_code(r.status), r.n_candidates, r.best_e.to_bits()))
            .expect("an answer")
    };
    let before = ask(1);
    assert_eq!(before.0, Status::Ok);
    assert_eq!(ask(PANIC_SEED).0, Status::Internal);
    assert_eq!(ask(PANIC_SEED).0, Status::Internal, "every time, not once");
    assert_eq!(ask(1), before, "the daemon serves on, with the same answer as before");
    let stats = server.join().expect("serve thread").expect("serve");
    assert_eq!((stats.served, stats.errors), (4, 2));
}

#[test]
fn an_admin_reload_without_a_reload_source_is_refused_with_the_reason() {
    let _serial = serial();
    let p = prefix("noreload");
    let server = serve_with_faults(&p, 1, None, None);
    let client = Client::connect(&p, T).expect("connect");
    let e = partdex::ipc::admin::request_reload(&p, None, T).unwrap_err();
    assert!(e.to_string().contains("no reload source"), "{e}");
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let reply = client.call_raw(T, |r| tiny(r, &req, 1, 1)).expect("an answer");
    assert_eq!(Status::from_code(reply.status), Status::Ok, "the daemon serves on");
    server.join().expect("serve thread").expect("serve");
}
