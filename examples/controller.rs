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
//! the prefix too. Refinement (docs/IPC.md, "Refinement options"; default: the daemon's
//! defaults): `--no-refine`, or any of `--refine-iters N`, `--refine-top K`,
//! `--score consistency|penetration-aware`, `--part-rule max-e|votes` (explicit options, the
//! others from `RefineOptions::DEFAULT`). Sampler (docs/IPC.md, "Sampler options"; default:
//! the paper's 100-step DDPM): `--steps N`, `--sampler ddpm|ddim`, `--eta F`; `--deadline-ms N` gives
//! each request a deadline (docs/IPC.md, "Deadlines").

use std::time::{Duration, Instant};

use partdex::engine::{PartRule, RefineOptions, SamplerKind, SamplerOptions, Score};
use partdex::ipc::types::{read_str, task_part, timing, GraspRequest, GraspResponse};
use partdex::ipc::Client;

/// The refinement a request asks for: `off`, else the explicit options if any were given,
/// else the daemon's defaults.
#[derive(Clone, Copy, Default)]
struct Refine {
    off: bool,
    explicit: Option<RefineOptions>,
}

impl Refine {
    /// Write this choice into `r`.
    fn set(self, r: &mut GraspRequest) {
        match (self.off, self.explicit) {
            (true, _) => r.set_refine_off(),
            (false, Some(o)) => r.set_refine(o),
            (false, None) => r.set_refine_default(),
        }
    }

    /// The explicit options, starting from the defaults.
    fn explicit(&mut self) -> &mut RefineOptions {
        self.explicit.get_or_insert(RefineOptions::DEFAULT)
    }
}

/// The command line.
struct Args {
    path: String,
    task: String,
    prefix: String,
    seed: u64,
    seeds: u64,
    samples: u32,
    json: bool,
    refine: Refine,
    sampler: SamplerOptions,
    /// Each request's deadline after sending (zero: none; docs/IPC.md, "Deadlines").
    deadline: Duration,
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
        refine: Refine::default(),
        sampler: SamplerOptions::PAPER,
        deadline: Duration::ZERO,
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
            "--no-refine" => a.refine.off = true,
            "--refine-iters" => {
                a.refine.explicit().iters =
                    number(value("--refine-iters")?, "--refine-iters")? as usize
            }
            "--refine-top" => {
                a.refine.explicit().top = number(value("--refine-top")?, "--refine-top")? as usize
            }
            "--score" => {
                a.refine.explicit().score = match value("--score")?.as_str() {
                    "consistency" => Score::Consistency,
                    "penetration-aware" => Score::PenetrationAware,
                    s => return Err(format!("--score: unknown score {s}")),
                }
            }
            "--part-rule" => {
                a.refine.explicit().part = match value("--part-rule")?.as_str() {
                    "max-e" => PartRule::MaxE,
                    "votes" => PartRule::Votes,
                    s => return Err(format!("--part-rule: unknown part rule {s}")),
                }
            }
            "--steps" => a.sampler.steps = number(value("--steps")?, "--steps")? as usize,
            "--sampler" => {
                let v = value("--sampler")?;
                a.sampler.kind = SamplerKind::from_name(&v)
                    .ok_or(format!("--sampler: unknown sampler {v} (ddpm or ddim)"))?
            }
            "--eta" => {
                a.sampler.eta = value("--eta")?.parse::<f32>().map_err(|e| format!("--eta: {e}"))?
            }
            "--deadline-ms" => {
                a.deadline =
                    Duration::from_millis(number(value("--deadline-ms")?, "--deadline-ms")?)
            }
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
    if a.refine.off && a.refine.explicit.is_some() {
        return Err(
            "--no-refine cannot be combined with --refine-iters/--refine-top/--score/--part-rule"
                .into(),
        );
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
        "refine": [r.refine_iters, r.refine_top, r.score, r.part_rule],
        "sampler": [r.sampler, r.steps],
        "task_part": [r.task_part_status, r.task_part, r.task_part_points],
        "candidates": r.candidates[..n]
            .iter()
            .map(|c| {
                serde_json::json!([
                    c.part,
                    c.sample,
                    c.e.to_bits(),
                    bits(&c.grasp),
                    c.refined,
                    c.penetration.to_bits(),
                    c.contact.to_bits()
                ])
            })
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
            a.refine.set(r);
            r.set_sampler(a.sampler);
            r.set_deadline_after(a.deadline);
        })?;
        let rtt = t0.elapsed();
        if a.json {
            println!("{}", json(seed, &reply));
            continue;
        }
        let part = obj.part_labels.get(reply.best_part as usize).copied().unwrap_or("?");
        println!(
            "seed {seed}: grasp on `{part}` (sample {}, E = {:.3}) wrist at {:?} m; model {}; {} {} steps; refine {} iterations, top {}; engine {} µs (refine {} µs), round trip {} µs",
            reply.best_sample,
            reply.best_e,
            reply.best_joints[0],
            read_str(&reply.model_id).unwrap_or("?"),
            if reply.sampler == partdex::ipc::types::sampler::DDIM { "ddim" } else { "ddpm" },
            reply.steps,
            reply.refine_iters,
            reply.refine_top,
            reply.timings_us[timing::ENGINE_TOTAL],
            reply.timings_us[timing::REFINE],
            rtt.as_micros()
        );
        if reply.task_part_status == task_part::TOO_FEW_POINTS {
            let label = obj.part_labels.get(reply.task_part as usize).copied().unwrap_or("?");
            println!(
                "seed {seed}: warning: the task's part `{label}` is not seen ({} points): the grasp is on another part; view the object from another side",
                reply.task_part_points
            );
        } else if reply.task_part_status == task_part::NOT_LISTED {
            println!(
                "seed {seed}: warning: no listed part label is the task's part: the grasp is on another part; check the labels (`partdex-infer once` prints the task's `targets`)"
            );
        }
    }
    Ok(())
}
