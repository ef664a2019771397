//! Whole requests (paper sizes, MiniLM bank, stand-in hand, shipped trigger sprayer): 5 parts ×
//! 1 sample and 3 parts × 4 samples, 2 threads; each unrefined and, next to it, with the
//! default refinement (`RefineOptions::DEFAULT`), so the refinement's cost reads side by side.

use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use partdex::engine::{Capacities, RefineOptions, Request};
use partdex::files::{load_engine, EngineFiles};
use partdex::model::WeightStorage;

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let pc = partdex::ply::read_ply(&root.join("weights/objects/trigger_sprayer.ply")).unwrap();
    let mask = pc.part_mask.clone().unwrap();
    let labels: Vec<&str> = pc.part_labels.iter().map(String::as_str).collect();
    let mut g = c.benchmark_group("request");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for storage in [WeightStorage::F32, WeightStorage::BF16] {
        let files = EngineFiles {
            weights: "synth:paper-minilm:0".into(),
            bank: root.join("weights/descriptions-minilm.safetensors"),
            hand: root.join("weights/hand-standin-right.safetensors"),
            storage,
            caps: Capacities::default(),
            allow_encoder_mismatch: false,
        };
        let mut eng = load_engine(&files).unwrap();
        let mut resp = eng.response();
        for (parts, samples) in [(5usize, 1usize), (3, 4)] {
            let keep = ((1u32 << parts) - 1) as u16;
            let m: Vec<u16> = mask.iter().map(|x| x & keep).collect();
            let req = Request {
                seed: 1,
                samples_per_part: samples,
                lambda: 0.005,
                min_part_points: 32,
                category: "trigger_sprayer",
                task: "use",
                part_labels: &labels[..parts],
                points: &pc.points,
                part_mask: &m,
                refine: RefineOptions::OFF,
                sampler: partdex::engine::SamplerOptions::PAPER,
            };
            g.bench_function(format!("{parts} parts x {samples} samples {storage:?}"), |b| {
                b.iter(|| eng.infer(&req, &mut resp).unwrap())
            });
            let refined = Request { refine: RefineOptions::DEFAULT, ..req };
            g.bench_function(
                format!("{parts} parts x {samples} samples {storage:?} refined"),
                |b| b.iter(|| eng.infer(&refined, &mut resp).unwrap()),
            );
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
