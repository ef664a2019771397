//! A load run against the daemon: N controller *processes* (this program started again as
//! children), each sending R requests back to back for the shipped sample objects, then a
//! summary: answered, busy, expired (the request's deadline passed in the queue,
//! `--deadline-ms`), mismatched (a reply whose per-part point counts are not those of the
//! object that was sent), foreign replies discarded, worst first answer, round-trip
//! percentiles, and the daemon's resident memory before and after.
//!
//!   cargo build --release --examples
//!   target/release/examples/load --serve --clients 8 --requests 100
//!   target/release/examples/load --serve --clients 16 --requests 30 --samples 8 --deadline-ms 2000
//!   target/release/examples/load --prefix partdex --clients 8 --requests 100   # a running daemon

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use clap::Parser;
use partdex::ipc::types::Status;
use partdex::ipc::{Client, ClientError};

#[derive(Parser, Debug)]
struct Args {
    /// Controller processes.
    #[arg(long, default_value_t = 8)]
    clients: usize,
    /// Requests per controller.
    #[arg(long, default_value_t = 100)]
    requests: usize,
    /// Samples per part of each request.
    #[arg(long, default_value_t = 1)]
    samples: u32,
    /// Each request's deadline, ms after it is sent (0: none; docs/IPC.md, "Deadlines").
    #[arg(long, default_value_t = 0)]
    deadline_ms: u64,
    /// Service prefix of the daemon.
    #[arg(long, default_value = partdex::ipc::DEFAULT_PREFIX)]
    prefix: String,
    /// Start a daemon (`partdex-infer serve` next to this program) under a fresh prefix.
    #[arg(long)]
    serve: bool,
    /// Directory of sample objects.
    #[arg(long, default_value = "weights/objects")]
    objects: PathBuf,
    /// Internal: run as controller number N.
    #[arg(long, hide = true)]
    child: Option<usize>,
}

struct Object {
    category: String,
    labels: Vec<String>,
    points: Vec<[f32; 3]>,
    mask: Vec<u16>,
    /// Points per part, as the daemon reports them back.
    part_points: Vec<u32>,
}

fn objects(dir: &Path) -> Result<Vec<Object>, Box<dyn std::error::Error>> {
    let mut paths: Vec<PathBuf> =
        std::fs::read_dir(dir)?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.retain(|p| p.extension().is_some_and(|x| x == "ply"));
    paths.sort();
    let mut out = Vec::new();
    for p in paths {
        let pc = partdex::ply::read_ply(&p)?;
        let Ok(obj) = pc.object(None) else { continue };
        let part_points = (0..obj.part_labels.len())
            .map(|n| obj.part_mask.iter().filter(|&&m| m & (1 << n) != 0).count() as u32)
            .collect();
        out.push(Object {
            category: obj.category.to_string(),
            labels: pc.part_labels.clone(),
            points: obj.points.to_vec(),
            mask: obj.part_mask.to_vec(),
            part_points,
        });
    }
    Ok(out)
}

/// One controller: connect, say so, wait for "go", send, report one line of numbers.
fn child(n: usize, a: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let objs = objects(&a.objects)?;
    let client = Client::connect(&a.prefix, Duration::from_secs(30))?;
    println!("ready");
    let mut go = String::new();
    std::io::stdin().read_line(&mut go)?;
    let (mut answered, mut busy, mut mismatched, mut failed) = (0u64, 0u64, 0u64, 0u64);
    let mut expired = 0u64;
    let mut rtts = Vec::with_capacity(a.requests);
    let mut engine_us = 0u64;
    let t0 = Instant::now();
    let mut first = None;
    for i in 0..a.requests {
        let o = &objs[(n + i) % objs.len()];
        let labels: Vec<&str> = o.labels.iter().map(String::as_str).collect();
        let t = Instant::now();
        let reply = client.call_raw(Duration::from_secs(120), |r| {
            Client::fill_cloud(r, &o.category, "hold", &labels, &o.points, &o.mask);
            r.seed = (n * 100_000 + i) as u64;
            r.samples_per_part = a.samples;
            r.set_deadline_after(Duration::from_millis(a.deadline_ms));
        });
        rtts.push(t.elapsed().as_secs_f64() * 1e3);
        match reply {
            Ok(r) if Status::from_code(r.status) == Status::Busy => busy += 1,
            Ok(r) if Status::from_code(r.status) == Status::Expired => expired += 1,
            Ok(r) => {
                answered += 1;
                engine_us += r.timings_us[partdex::ipc::types::timing::ENGINE_TOTAL] as u64;
                first.get_or_insert(t0.elapsed());
                // parts whose label the bank does not know report 0 points
                let unknown = partdex::ipc::types::part_status::UNKNOWN_LABEL;
                let parts_differ = r.n_parts as usize != o.part_points.len()
                    || o.part_points
                        .iter()
                        .enumerate()
                        .any(|(p, &sent)| r.part_status[p] != unknown && r.part_points[p] != sent);
                if parts_differ {
                    mismatched += 1;
                }
            }
            Err(ClientError::DaemonGone) => return Err("the daemon died".into()),
            Err(e) => {
                eprintln!("controller {n}: {e}");
                failed += 1;
            }
        }
    }
    let first_ms = first.map_or(f64::NAN, |d| d.as_secs_f64() * 1e3);
    let list: Vec<String> = rtts.iter().map(|x| format!("{x:.3}")).collect();
    println!(
        "result {answered} {busy} {mismatched} {failed} {} {first_ms:.3} {engine_us} {expired} {}",
        client.discarded_replies(),
        list.join(",")
    );
    Ok(())
}

fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Start `partdex-infer serve` (next to this program) under a fresh prefix, set in `a`.
fn start_daemon(a: &mut Args, exe: &Path) -> Result<Child, Box<dyn std::error::Error>> {
    a.prefix = format!("partdex-load-{}", std::process::id());
    let bin = exe
        .parent()
        .and_then(|d| d.parent())
        .map(|d| d.join("partdex-infer"))
        .ok_or("cannot find partdex-infer next to this program")?;
    Ok(Command::new(bin)
        .args(["serve", "--prefix", &a.prefix])
        .env("PARTDEX_LOG", "warn")
        .stdout(Stdio::null())
        .spawn()?)
}

/// A started controller and its output.
type Controller = (Child, BufReader<ChildStdout>);

/// Start the controllers (this program again, `--child N`) and wait until each says "ready".
fn spawn_controllers(a: &Args, exe: &Path) -> Result<Vec<Controller>, Box<dyn std::error::Error>> {
    let mut kids = Vec::new();
    for n in 0..a.clients {
        let mut c = Command::new(exe)
            .args(["--child", &n.to_string(), "--prefix", &a.prefix])
            .args(["--requests", &a.requests.to_string(), "--samples", &a.samples.to_string()])
            .args(["--deadline-ms", &a.deadline_ms.to_string()])
            .arg("--objects")
            .arg(&a.objects)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()?;
        let mut out = BufReader::new(c.stdout.take().ok_or("child stdout")?);
        let mut line = String::new();
        out.read_line(&mut line)?;
        if !line.starts_with("ready") {
            return Err(format!("controller {n} did not start: {line:?}").into());
        }
        kids.push((c, out));
    }
    Ok(kids)
}

/// The controllers' results added up.
#[derive(Default)]
struct Totals {
    answered: u64,
    busy: u64,
    expired: u64,
    mismatched: u64,
    failed: u64,
    discarded: u64,
    engine_us: u64,
    first_ms: f64,
    rtts: Vec<f64>,
}

impl Totals {
    /// Add controller `n`'s `result …` line.
    fn add(&mut self, n: usize, line: &str) -> Result<(), Box<dyn std::error::Error>> {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 10 || f[0] != "result" {
            return Err(format!("controller {n} reported {line:?}").into());
        }
        let num = |i: usize| f[i].parse::<u64>().unwrap_or(0);
        self.answered += num(1);
        self.busy += num(2);
        self.mismatched += num(3);
        self.failed += num(4);
        self.discarded += num(5);
        self.first_ms = self.first_ms.max(f[6].parse().unwrap_or(f64::NAN));
        self.engine_us += num(7);
        self.expired += num(8);
        self.rtts.extend(f[9].split(',').filter_map(|x| x.parse::<f64>().ok()));
        Ok(())
    }

    /// Print the summary table (RSS in KiB before and after, wall time of the run).
    fn print(mut self, a: &Args, rss: [Option<u64>; 2], wall: Duration) {
        let Totals { answered, busy, expired, mismatched, failed, discarded, first_ms, .. } = self;
        self.rtts.sort_by(f64::total_cmp);
        let rtts = &self.rtts;
        let q = |p: f64| {
            rtts.get(((rtts.len().max(1) - 1) as f64 * p) as usize).copied().unwrap_or(0.0)
        };
        let mb = |k: Option<u64>| k.map_or("?".into(), |k| format!("{:.1}", k as f64 / 1024.0));
        println!("| clients × requests | deadline | answered | busy | expired | failed | mismatched | foreign replies discarded | worst first answer | round trip p50 / p99 / max | engine mean | daemon RSS before → after | wall |");
        println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---|---:|");
        let deadline =
            if a.deadline_ms == 0 { "none".to_string() } else { format!("{} ms", a.deadline_ms) };
        println!(
            "| {} × {} | {deadline} | {answered} | {busy} | {expired} | {failed} | {mismatched} | {discarded} | {first_ms:.0} ms | {:.0} / {:.0} / {:.0} ms | {:.0} ms | {} → {} MB | {:.1} s |",
            a.clients,
            a.requests,
            q(0.5),
            q(0.99),
            q(1.0),
            self.engine_us as f64 / 1e3 / answered.max(1) as f64,
            mb(rss[0]),
            mb(rss[1]),
            wall.as_secs_f64()
        );
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut a = Args::parse();
    if let Some(n) = a.child {
        return child(n, &a);
    }
    let exe = std::env::current_exe()?;
    let daemon = if a.serve { Some(start_daemon(&mut a, &exe)?) } else { None };
    let probe = Client::connect(&a.prefix, Duration::from_secs(60))?;
    let health = probe.health(Duration::from_secs(5))?.ok_or("no heartbeat from the daemon")?;
    let pid = health.health.pid;
    let rss_before = rss_kib(pid);
    drop(probe);
    let mut kids = spawn_controllers(&a, &exe)?;
    let t0 = Instant::now();
    for (c, _) in &mut kids {
        writeln!(c.stdin.as_mut().ok_or("child stdin")?, "go")?;
    }
    let mut totals = Totals::default();
    for (n, (mut c, mut out)) in kids.into_iter().enumerate() {
        let mut line = String::new();
        out.read_line(&mut line)?;
        let _ = c.wait();
        totals.add(n, &line)?;
    }
    let wall = t0.elapsed();
    let (mismatched, failed) = (totals.mismatched, totals.failed);
    totals.print(&a, [rss_before, rss_kib(pid)], wall);
    if let Some(mut d) = daemon {
        let _ = d.kill();
        let _ = d.wait();
    }
    if mismatched > 0 || failed > 0 {
        return Err(format!("{mismatched} mismatched, {failed} failed").into());
    }
    Ok(())
}
