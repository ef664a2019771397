//! `partdex-infer bench`: llama-bench-style latency report of whole requests — repetitions after
//! warm-up, p50/p90/p99/max per stage and per request, over a threads × parts × samples sweep,
//! with the machine (CPU model, kernel instruction set) — as a markdown table or JSON.

use std::fmt::Write as _;

use std::path::Path;

use partdex::engine::{Engine, Request, Response, Timings};
use partdex::object::{ObjectError, RequestParams};
use serde_json::json;

use crate::cli::EngineArgs;

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Repetitions per configuration (after warm-up).
    pub reps: usize,
    /// Warm-up requests per configuration.
    pub warmup: usize,
    /// (parts, samples) pairs.
    pub sweep: Vec<(usize, usize)>,
}

/// One row of the report.
#[derive(Debug, Clone)]
pub struct BenchRow {
    /// Worker threads.
    pub threads: usize,
    /// Parts used.
    pub parts: usize,
    /// Samples per part.
    pub samples: usize,
    /// Per-repetition timings.
    pub timings: Vec<Timings>,
}

/// The CPU model name (from /proc/cpuinfo on Linux).
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// Quantile (0..=1) of microsecond samples, in milliseconds.
pub fn quantile_ms(v: &mut [u32], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_unstable();
    let i = ((v.len() - 1) as f64 * q).round() as usize;
    v[i] as f64 / 1000.0
}

/// Measure `req` restricted to its first `parts` parts with `samples` samples per part.
pub fn measure(
    engine: &mut Engine,
    req: &Request<'_>,
    mask: &mut Vec<u16>,
    parts: usize,
    samples: usize,
    o: &BenchOptions,
) -> Result<BenchRow, String> {
    let keep: u16 = if parts >= 16 { u16::MAX } else { ((1u32 << parts) - 1) as u16 };
    mask.clear();
    mask.extend(req.part_mask.iter().map(|m| m & keep));
    let r = Request {
        part_labels: &req.part_labels[..parts.min(req.part_labels.len())],
        part_mask: mask,
        samples_per_part: samples,
        ..*req
    };
    let mut resp: Response = engine.response();
    let mut timings = Vec::with_capacity(o.reps);
    for i in 0..o.warmup + o.reps {
        let rr = Request { seed: r.seed.wrapping_add(i as u64), ..r };
        engine.infer(&rr, &mut resp).map_err(|e| e.to_string())?;
        if i >= o.warmup {
            timings.push(resp.timings);
        }
    }
    Ok(BenchRow { threads: engine.capacities().threads, parts, samples, timings })
}

fn stage(rows: &BenchRow, f: impl Fn(&Timings) -> u32) -> Vec<u32> {
    rows.timings.iter().map(f).collect()
}

/// Markdown table of the rows.
pub fn markdown(rows: &[BenchRow], header: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{header}\n");
    let _ = writeln!(s, "| threads | parts | samples | cand. | reps | p50 ms | p90 ms | p99 ms | max ms | encode p50 | context p50 | denoise p50 | hand+E p50 |");
    let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let mut tot = stage(r, |t| t.total_us);
        let (p50, p90, p99, max) = (
            quantile_ms(&mut tot, 0.5),
            quantile_ms(&mut tot, 0.9),
            quantile_ms(&mut tot, 0.99),
            quantile_ms(&mut tot, 1.0),
        );
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {p50:.1} | {p90:.1} | {p99:.1} | {max:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
            r.threads,
            r.parts,
            r.samples,
            r.parts * r.samples,
            r.timings.len(),
            quantile_ms(&mut stage(r, |t| t.encode_us), 0.5),
            quantile_ms(&mut stage(r, |t| t.context_us), 0.5),
            quantile_ms(&mut stage(r, |t| t.denoise_us), 0.5),
            quantile_ms(&mut stage(r, |t| t.select_us), 0.5),
        );
    }
    s
}

/// JSON of the rows.
pub fn to_json(rows: &[BenchRow], machine: serde_json::Value) -> serde_json::Value {
    let rows: Vec<_> = rows
        .iter()
        .map(|r| {
            let q = |f: &dyn Fn(&Timings) -> u32| {
                let mut v = stage(r, f);
                json!({"p50": quantile_ms(&mut v, 0.5), "p90": quantile_ms(&mut v, 0.9), "p99": quantile_ms(&mut v, 0.99), "max": quantile_ms(&mut v, 1.0)})
            };
            json!({
                "threads": r.threads, "parts": r.parts, "samples": r.samples, "reps": r.timings.len(),
                "total_ms": q(&|t| t.total_us), "encode_ms": q(&|t| t.encode_us), "context_ms": q(&|t| t.context_us),
                "denoise_ms": q(&|t| t.denoise_us), "select_ms": q(&|t| t.select_us),
            })
        })
        .collect();
    json!({"machine": machine, "rows": rows})
}

/// `parts x samples` pairs of `--sweep` (comma-separated, e.g. `5x1,3x4`).
fn parse_sweep(sweep: &str) -> Result<Vec<(usize, usize)>, String> {
    sweep
        .split(',')
        .map(|p| {
            let (a, b) = p.split_once('x').ok_or(format!("bad sweep entry `{p}`"))?;
            Ok((
                a.trim().parse().map_err(|_| format!("bad parts in `{p}`"))?,
                b.trim().parse().map_err(|_| format!("bad samples in `{p}`"))?,
            ))
        })
        .collect()
}

/// `partdex-infer bench`: measure the sweep for every thread count of `threads` (comma-separated)
/// and print the report (markdown, or JSON with `json`).
#[allow(clippy::too_many_arguments)]
pub fn command(
    object: &Path,
    task: &str,
    threads: &str,
    sweep: &str,
    reps: usize,
    warmup: usize,
    json: bool,
    engine: &EngineArgs,
) -> Result<(), String> {
    let pc = partdex::ply::read_ply(object).map_err(|e| e.to_string())?;
    let obj = pc.object(None).map_err(|e| match e {
        ObjectError::NoCategory => "object has no category",
        ObjectError::NoPartMask => "object has no part_mask",
    })?;
    let opts = BenchOptions { reps, warmup, sweep: parse_sweep(sweep)? };
    let params = RequestParams {
        seed: 0,
        samples_per_part: 1,
        lambda: 0.005,
        min_part_points: 32,
        refine: partdex::engine::RefineOptions::DEFAULT,
    };
    let req = obj.request(task, params);
    let n_labels = obj.part_labels.len();
    let mut rows = Vec::new();
    let mut variant = String::new();
    let mut model_id = String::new();
    for t in threads.split(',') {
        let t: usize = t.trim().parse().map_err(|_| format!("bad thread count `{t}`"))?;
        let mut a = engine.clone();
        a.threads = Some(t);
        let mut eng = partdex::files::load_engine(&a.files()?).map_err(|e| e.to_string())?;
        variant = eng.isa().name().to_string();
        model_id = eng.model().model_id.clone();
        let mut mask = Vec::with_capacity(req.part_mask.len());
        for &(p, k) in &opts.sweep {
            rows.push(measure(&mut eng, &req, &mut mask, p.min(n_labels), k, &opts)?);
        }
    }
    let machine = serde_json::json!({
        "cpu": cpu_model(), "kernels": variant, "model": model_id, "object": object.display().to_string(),
        "storage": format!("{:?}", engine.files()?.storage), "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
    });
    if json {
        println!("{}", serde_json::to_string_pretty(&to_json(&rows, machine)).unwrap_or_default());
    } else {
        let header = format!("partdex-infer bench — {} | kernels {} | model {} | object {} | {} reps after {} warm-up", machine["cpu"].as_str().unwrap_or("?"), variant, model_id, object.display(), reps, warmup);
        println!("{}", markdown(&rows, &header));
    }
    Ok(())
}
