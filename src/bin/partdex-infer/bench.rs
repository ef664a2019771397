//! `partdex-infer bench`: llama-bench-style latency report of whole requests — repetitions after
//! warm-up, p50/p90/p99/max per stage and per request, over a threads × parts × samples ×
//! refinement sweep, with the machine (CPU model, kernel instruction set) — as a markdown table
//! or JSON. The refinement settings of one configuration are measured one after the other in
//! the same run, so their rows compare side by side (docs/PERFORMANCE.md).

use std::fmt::Write as _;

use std::path::PathBuf;

use partdex::engine::{Engine, RefineOptions, Request, Response, SamplerOptions, Score, Timings};
use partdex::object::{ObjectError, RequestParams};
use serde_json::json;

use crate::args::{parse_steps, part_rule_name, sampler_label, score_name, EngineArgs};

/// The options of `bench` (its command-line arguments).
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Object to request grasps for.
    #[arg(long, default_value = "weights/objects/trigger_sprayer.ply")]
    pub object: PathBuf,
    /// Task.
    #[arg(long, default_value = "use")]
    pub task: String,
    /// Thread counts to run (comma-separated).
    #[arg(long, default_value = "2")]
    pub threads_list: String,
    /// parts x samples pairs (comma-separated, e.g. 5x1,3x4).
    #[arg(long, default_value = "1x1,5x1,3x4,5x2")]
    pub sweep: String,
    /// Refinement settings to measure, each a row beside the others (comma-separated): `off`,
    /// `default` (the engine's defaults), `close` (the defaults with the closing term,
    /// docs/ENGINE.md, "Refinement"), or `ITERS:TOP[:SCORE]` with SCORE `consistency` or
    /// `penetration-aware` and the engine's default part rule (votes); e.g. `off,default` shows
    /// what refinement costs.
    #[arg(long, default_value = "default")]
    pub refine: String,
    /// Sampler steps to measure, each a row beside the others (comma-separated; 0 = the
    /// model's T), with `--sampler` and `--eta`; e.g. `--steps 100,10 --sampler ddim`.
    #[arg(long, default_value = "0")]
    pub steps: String,
    #[command(flatten)]
    pub sampler: crate::args::SamplerArgs,
    /// Repetitions per configuration.
    #[arg(long, default_value_t = 10)]
    pub reps: usize,
    /// Warm-up requests per configuration.
    #[arg(long, default_value_t = 2)]
    pub warmup: usize,
    /// Print JSON instead of markdown.
    #[arg(long)]
    pub json: bool,
}

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Repetitions per configuration (after warm-up).
    pub reps: usize,
    /// Warm-up requests per configuration.
    pub warmup: usize,
    /// (parts, samples) pairs.
    pub sweep: Vec<(usize, usize)>,
    /// Refinement settings, each with its label as given on the command line.
    pub refine: Vec<(String, RefineOptions)>,
    /// Sampler settings.
    pub samplers: Vec<SamplerOptions>,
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
    /// The refinement setting's label (`off`, `default`, `8:4`, …).
    pub refine_label: String,
    /// The refinement options measured.
    pub refine: RefineOptions,
    /// The sampler measured (steps resolved: the model's T for 0).
    pub sampler: SamplerOptions,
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

/// Measure `req` restricted to its first `parts` parts with `samples` samples per part, the
/// refinement setting `refine` (label, options) and the sampler `sampler`.
pub fn measure(
    engine: &mut Engine,
    req: &Request<'_>,
    mask: &mut Vec<u16>,
    (parts, samples): (usize, usize),
    (refine, sampler): (&(String, RefineOptions), SamplerOptions),
    o: &BenchOptions,
) -> Result<BenchRow, String> {
    let keep: u16 = if parts >= 16 { u16::MAX } else { ((1u32 << parts) - 1) as u16 };
    mask.clear();
    mask.extend(req.part_mask.iter().map(|m| m & keep));
    let r = Request {
        part_labels: &req.part_labels[..parts.min(req.part_labels.len())],
        part_mask: mask,
        samples_per_part: samples,
        refine: refine.1,
        sampler,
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
    Ok(BenchRow {
        threads: engine.capacities().threads,
        parts,
        samples,
        refine_label: refine.0.clone(),
        refine: refine.1,
        sampler: resp.sampler,
        timings,
    })
}

fn stage(rows: &BenchRow, f: impl Fn(&Timings) -> u32) -> Vec<u32> {
    rows.timings.iter().map(f).collect()
}

/// Markdown table of the rows.
pub fn markdown(rows: &[BenchRow], header: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{header}\n");
    let _ = writeln!(s, "| threads | parts | samples | cand. | sampler | refine | reps | p50 ms | p90 ms | p99 ms | max ms | encode p50 | context p50 | denoise p50 | hand+E p50 | refine p50 | refine % of p50 |");
    let _ = writeln!(
        s,
        "|---:|---:|---:|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    for r in rows {
        let mut tot = stage(r, |t| t.total_us);
        let (p50, p90, p99, max) = (
            quantile_ms(&mut tot, 0.5),
            quantile_ms(&mut tot, 0.9),
            quantile_ms(&mut tot, 0.99),
            quantile_ms(&mut tot, 1.0),
        );
        let refine = quantile_ms(&mut stage(r, |t| t.refine_us), 0.5);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {p50:.1} | {p90:.1} | {p99:.1} | {max:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {refine:.1} | {:.1} |",
            r.threads,
            r.parts,
            r.samples,
            r.parts * r.samples,
            sampler_label(&r.sampler),
            r.refine_label,
            r.timings.len(),
            quantile_ms(&mut stage(r, |t| t.encode_us), 0.5),
            quantile_ms(&mut stage(r, |t| t.context_us), 0.5),
            quantile_ms(&mut stage(r, |t| t.denoise_us), 0.5),
            quantile_ms(&mut stage(r, |t| t.select_us), 0.5),
            if p50 > 0.0 { 100.0 * refine / p50 } else { 0.0 },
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
                "refine": r.refine_label, "refine_iters": r.refine.iters, "refine_top": r.refine.top,
                "score": score_name(r.refine.score), "part_rule": part_rule_name(r.refine.part),
                "sampler": r.sampler.kind.name(), "steps": r.sampler.steps, "eta": r.sampler.eta,
                "total_ms": q(&|t| t.total_us), "encode_ms": q(&|t| t.encode_us), "context_ms": q(&|t| t.context_us),
                "denoise_ms": q(&|t| t.denoise_us), "select_ms": q(&|t| t.select_us), "refine_ms": q(&|t| t.refine_us),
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

/// The settings of `--refine` (comma-separated `off`, `default`, `ITERS:TOP[:SCORE]`), each
/// with its label.
fn parse_refine(list: &str) -> Result<Vec<(String, RefineOptions)>, String> {
    list.split(',')
        .map(|entry| {
            let e = entry.trim();
            let o = match e {
                "off" => RefineOptions::OFF,
                "default" => RefineOptions::DEFAULT,
                "close" => RefineOptions { close: true, ..RefineOptions::DEFAULT },
                _ => {
                    let bad = || {
                        format!("bad refine entry `{e}` (off, default, close or ITERS:TOP[:SCORE])")
                    };
                    let mut f = e.split(':');
                    let mut count = || f.next().and_then(|v| v.trim().parse().ok()).ok_or_else(bad);
                    let (iters, top) = (count()?, count()?);
                    let score = match f.next().map(str::trim) {
                        None | Some("consistency") => Score::Consistency,
                        Some("penetration-aware") => Score::PenetrationAware,
                        Some(_) => return Err(bad()),
                    };
                    if f.next().is_some() {
                        return Err(bad());
                    }
                    RefineOptions { iters, top, score, ..RefineOptions::DEFAULT }
                }
            };
            Ok((e.to_string(), o))
        })
        .collect()
}

/// `partdex-infer bench`: measure the sweep for every thread count of `--threads-list`
/// (comma-separated) and every refinement setting, and print the report (markdown, or JSON).
pub fn command(a: &BenchArgs, engine: &EngineArgs) -> Result<(), String> {
    let (object, task) = (&a.object, a.task.as_str());
    let pc = partdex::ply::read_ply(object).map_err(|e| e.to_string())?;
    let obj = pc.object(None).map_err(|e| match e {
        ObjectError::NoCategory => "object has no category",
        ObjectError::NoPartMask => "object has no part_mask",
    })?;
    let opts = BenchOptions {
        reps: a.reps,
        warmup: a.warmup,
        sweep: parse_sweep(&a.sweep)?,
        refine: parse_refine(&a.refine)?,
        samplers: parse_steps(&a.steps)?.into_iter().map(|s| a.sampler.options(s)).collect(),
    };
    let params = RequestParams {
        seed: 0,
        samples_per_part: 1,
        lambda: 0.005,
        min_part_points: 32,
        refine: RefineOptions::DEFAULT,
        sampler: partdex::engine::SamplerOptions::PAPER,
    };
    let req = obj.request(task, params);
    let n_labels = obj.part_labels.len();
    let mut rows = Vec::new();
    let mut variant = String::new();
    let mut model_id = String::new();
    for t in a.threads_list.split(',') {
        let t: usize = t.trim().parse().map_err(|_| format!("bad thread count `{t}`"))?;
        let mut a = engine.clone();
        a.threads = Some(t);
        let mut eng = partdex::files::load_engine(&a.files()?).map_err(|e| e.to_string())?;
        variant = eng.isa().name().to_string();
        model_id = eng.model().model_id.clone();
        let mut mask = Vec::with_capacity(req.part_mask.len());
        for &(p, k) in &opts.sweep {
            // the settings of one configuration back to back: their rows compare side by side
            for &sampler in &opts.samplers {
                for refine in &opts.refine {
                    let setting = (refine, sampler);
                    rows.push(measure(
                        &mut eng,
                        &req,
                        &mut mask,
                        (p.min(n_labels), k),
                        setting,
                        &opts,
                    )?);
                }
            }
        }
    }
    let machine = serde_json::json!({
        "cpu": cpu_model(), "kernels": variant, "model": model_id, "object": object.display().to_string(),
        "storage": format!("{:?}", engine.files()?.storage), "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
    });
    if a.json {
        let text =
            serde_json::to_string_pretty(&to_json(&rows, machine)).map_err(|e| e.to_string())?;
        crate::output::println(&text)?;
    } else {
        let header = format!("partdex-infer bench — {} | kernels {} | model {} | object {} | {} reps after {} warm-up", machine["cpu"].as_str().unwrap_or("?"), variant, model_id, object.display(), a.reps, a.warmup);
        crate::output::println(&markdown(&rows, &header))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refine_settings_parse_with_their_labels() {
        let got = parse_refine("off, default,16:2,3:0:penetration-aware").unwrap();
        let o = |iters, top, score| RefineOptions { iters, top, score, ..RefineOptions::DEFAULT };
        assert_eq!(
            got,
            [
                ("off".to_string(), RefineOptions::OFF),
                ("default".to_string(), RefineOptions::DEFAULT),
                ("16:2".to_string(), o(16, 2, Score::Consistency)),
                ("3:0:penetration-aware".to_string(), o(3, 0, Score::PenetrationAware)),
            ]
        );
        for bad in ["", "on", "8", "8:x", "8:4:fast", "8:4:consistency:1"] {
            assert!(parse_refine(bad).unwrap_err().contains("bad refine entry"), "{bad}");
        }
    }
}
