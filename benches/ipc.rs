//! Round trip through the real daemon (`partdex-infer serve`) with a trivial request (no points,
//! answered at validation), per wait mode: criterion's timing of the round trip plus a printed
//! p50/p90/p99/max of the IPC overhead (round trip minus the daemon's own time).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use partdex::ipc::types::timing;
use partdex::ipc::Client;

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let fx = root.join("tests/fixtures");
    let mut g = c.benchmark_group("ipc");
    g.sample_size(20).measurement_time(Duration::from_secs(3));
    println!("\n| wait mode | p50 µs | p90 µs | p99 µs | max µs | (IPC overhead = round trip − daemon time, 2000 requests) |");
    println!("|---|---:|---:|---:|---:|---|");
    for mode in ["spin-then-block", "block", "spin"] {
        let prefix = format!("partdex-bench-{}-{mode}", std::process::id());
        let mut child = Command::new(env!("CARGO_BIN_EXE_partdex-infer"))
            .args(["serve", "--prefix", &prefix, "--wait", mode, "--threads", "1"])
            .arg("--weights")
            .arg(fx.join("tiny-f32.safetensors"))
            .arg("--bank")
            .arg(fx.join("tiny-bank.safetensors"))
            .arg("--hand")
            .arg(fx.join("hand-test.safetensors"))
            .env("PARTDEX_LOG", "error")
            .stdout(Stdio::null())
            .spawn()
            .expect("start the daemon");
        let client = Client::connect(&prefix, Duration::from_secs(30)).expect("connect");
        let trivial = |r: &mut partdex::ipc::GraspRequest| r.n_points = 0;
        let mut over = Vec::with_capacity(2000);
        for i in 0..2200 {
            let t0 = Instant::now();
            let reply = client.call_raw(Duration::from_secs(5), trivial).expect("reply");
            let rtt = t0.elapsed().as_micros() as i64;
            if i >= 200 {
                over.push((rtt - reply.timings_us[timing::DAEMON_TOTAL] as i64).max(0) as u64);
            }
        }
        over.sort_unstable();
        let q = |p: f64| over[((over.len() - 1) as f64 * p) as usize];
        println!("| {mode} | {} | {} | {} | {} | |", q(0.5), q(0.9), q(0.99), over[over.len() - 1]);
        g.bench_function(format!("round trip, trivial request, {mode}"), |b| {
            b.iter(|| client.call_raw(Duration::from_secs(5), trivial).unwrap())
        });
        drop(client);
        let _ = child.kill();
        let _ = child.wait();
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
