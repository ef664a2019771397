//! A minimal hand controller: loads a sample object, asks the running daemon for a grasp over
//! iceoryx2 (request written in place in shared memory), prints it and the round-trip latency.
//!
//!   cargo run --release -- serve &                      # the daemon
//!   cargo run --release --example controller -- weights/objects/mug.ply use
//!
//! Options: `--prefix P` (service prefix), `--seed S` (first seed, default 0), `--seeds N`
//! (requests, seeds S..S+N, default 3), `--samples K` (per part, default 2), `--json` (one JSON
//! line per reply with every float as its f32 bit pattern, for bit-exact comparisons, e.g. with
//! `examples/controller.py` in `tools/tests/test_controller.py`). A third positional argument is
//! the prefix too.

use std::time::{Duration, Instant};

use partdex::ipc::types::{read_str, GraspResponse};
use partdex::ipc::Client;

/// The command line.
struct Args {
    path: String,
    task: String,
    prefix: String,
    seed: u64,
    seeds: u64,
    samples: u32,
    json: bool,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        path: "weights/objects/mug.ply".into(),
        task: "use".into(),
        prefix: partdex::ipc::DEFAULT_PREFIX.into(),
        seed: 0,
        seeds: 3,
        samples: 2,
        json: false,
    };
    let mut positional = 0;
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        let number = |v: String, name: &str| v.parse::<u64>().map_err(|e| format!("{name}: {e}"));
        match arg.as_str() {
            "--prefix" => a.prefix = value("--prefix")?,
            "--seed" => a.seed = number(value("--seed")?, "--seed")?,
            "--seeds" => a.seeds = number(value("--seeds")?, "--seeds")?,
            "--samples" => {
                a.samples = u32::try_from(number(value("--samples")?, "--samples")?)
                    .map_err(|e| format!("--samples: {e}"))?
            }
            "--json" => a.json = true,
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            _ => {
                match positional {
                    0 => a.path = arg,
                    1 => a.task = arg,
                    2 => a.prefix = arg,
                    _ => return Err(format!("unexpected argument {arg}")),
                }
                positional += 1;
            }
        }
    }
    Ok(a)
}

/// A reply as one JSON object; floats as their bit patterns (u32), so equal means bit-equal.
fn json(seed: u64, r: &GraspResponse) -> serde_json::Value {
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let n = (r.n_candidates as usize).min(r.candidates.len());
    let parts = (r.n_parts as usize).min(r.part_status.len());
    serde_json::json!({
        "seed": seed,
        "status": r.status,
        "error": read_str(&r.error).unwrap_or("?"),
        "model_id": read_str(&r.model_id).unwrap_or("?"),
        "best_part": r.best_part,
        "best_sample": r.best_sample,
        "best_e": r.best_e.to_bits(),
        "best_grasp": bits(&r.best_grasp),
        "best_joints": bits(r.best_joints.as_flattened()),
        "best_vertices": bits(r.best_vertices.as_flattened()),
        "variant": r.variant,
        "warnings": r.warnings,
        "candidates": r.candidates[..n]
            .iter()
            .map(|c| serde_json::json!([c.part, c.sample, c.e.to_bits(), bits(&c.grasp)]))
            .collect::<Vec<_>>(),
        "part_status": &r.part_status[..parts],
        "part_points": &r.part_points[..parts],
    })
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a = parse_args()?;
    let cloud = partdex::ply::read_ply(a.path.as_ref())?;
    let obj = cloud.object(None)?;

    let client = Client::connect(&a.prefix, Duration::from_secs(10))?;
    for seed in a.seed..a.seed + a.seeds {
        let t0 = Instant::now();
        let reply = client.call(Duration::from_secs(30), |r| {
            Client::fill_cloud(
                r,
                obj.category,
                &a.task,
                &obj.part_labels,
                obj.points,
                obj.part_mask,
            );
            r.seed = seed;
            r.samples_per_part = a.samples;
        })?;
        let rtt = t0.elapsed();
        if a.json {
            println!("{}", json(seed, &reply));
            continue;
        }
        let part = obj.part_labels.get(reply.best_part as usize).copied().unwrap_or("?");
        println!(
            "seed {seed}: grasp on `{part}` (sample {}, E = {:.3}) wrist at {:?} m; model {}; engine {} µs, round trip {} µs",
            reply.best_sample,
            reply.best_e,
            reply.best_joints[0],
            read_str(&reply.model_id).unwrap_or("?"),
            reply.timings_us[6],
            rtt.as_micros()
        );
    }
    Ok(())
}
