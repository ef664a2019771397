//! Model stages at the paper configuration (MiniLM-width text, synthesised weights): one point
//! encoder, the text cross-attention + context, the context keys/values, and one denoiser step at
//! B = 1, 5, 16, 32 candidates (2 threads, as the daemon runs).

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use partdex::config::ModelConfig;
use partdex::model::{Model, WeightStorage};
use partdex::par::Pool;
use partdex::ModelWeights;

fn bench(c: &mut Criterion) {
    let w = ModelWeights::synthesize(&ModelConfig::paper_minilm(), 0, "paper-minilm").unwrap();
    let v = partdex_kernels::cpu::detect();
    let mut g = c.benchmark_group("model");
    g.sample_size(10).measurement_time(Duration::from_secs(3));
    for storage in [WeightStorage::F32, WeightStorage::BF16] {
        let m = Model::new(&w, storage, v).unwrap();
        let pts: Vec<[f32; 3]> = (0..2048)
            .map(|i| {
                let t = i as f32 * 0.37;
                [0.04 * t.cos(), 0.04 * t.sin(), 0.1 * (i as f32 / 2048.0)]
            })
            .collect();
        let mut ews = m.obj_encoder.workspace();
        if storage == WeightStorage::F32 {
            g.bench_function("encoder 2048 points", |b| {
                b.iter(|| m.obj_encoder.encode(v, &pts, &m.config.sa_radius, &mut ews))
            });
            m.obj_encoder.encode(v, &pts, &m.config.sa_radius, &mut ews);
            let geo = ews.feats.last().unwrap().clone();
            let (cat, part) = (vec![0.1f32; 40 * 384], vec![0.2f32; 20 * 384]);
            let mut tws = m.text.workspace();
            let mut ctx = vec![0f32; m.max_context() * 512];
            g.bench_function("text cross-attention + context (40 x 20 tokens)", |b| {
                b.iter(|| m.context(&geo, &geo, &cat, 40, &part, 20, &mut tws, &mut ctx))
            });
            let mut kv = m.eps_model.kv_cache(1, m.max_context());
            let mut scratch = vec![0f32; m.eps_model.kv_scratch_len(m.max_context())];
            g.bench_function("context k/v, 4 blocks, 72 tokens", |b| {
                b.iter(|| m.eps_model.fill_kv(v, &ctx, 72, 0, &mut kv, &mut scratch))
            });
        }
        // one context slot per part, as a request of 5 parts has (the B = 5 "5 parts" row);
        // the other rows attend to slot 0 alone
        let parts = 5;
        let mut kv = m.eps_model.kv_cache(parts, m.max_context());
        let mut scratch = vec![0f32; m.eps_model.kv_scratch_len(m.max_context())];
        for slot in 0..parts {
            let ctx: Vec<f32> = (0..m.max_context() * 512)
                .map(|i| 0.01 * ((i + slot) as f32 * 0.37).sin())
                .collect();
            m.eps_model.fill_kv(v, &ctx, 72, slot, &mut kv, &mut scratch);
        }
        let pool = Pool::new(2, Duration::from_micros(200)).unwrap();
        for bsz in [1usize, 5, 16, 32] {
            let x = vec![0.5f32; bsz * 61];
            let mut eps = vec![0f32; bsz * 61];
            let slots = vec![0usize; bsz];
            let mut dws = m.eps_model.workspace(bsz, m.max_context(), 2);
            g.throughput(Throughput::Elements((2 * m.eps_model.step_macs() * bsz) as u64));
            g.bench_with_input(
                BenchmarkId::new(format!("denoiser step {storage:?}"), bsz),
                &bsz,
                |b, &bsz| {
                    b.iter(|| {
                        m.eps_model.forward(v, &pool, &x, bsz, 50, &slots, &kv, &mut dws, &mut eps)
                    })
                },
            );
        }
        // the request's case: 5 candidates, each attending to its own part's context, the
        // timestep advancing as in the loop
        let bsz = parts;
        let x = vec![0.5f32; bsz * 61];
        let mut eps = vec![0f32; bsz * 61];
        let slots: Vec<usize> = (0..bsz).collect();
        let mut dws = m.eps_model.workspace(bsz, m.max_context(), 2);
        let mut t = 0usize;
        g.throughput(Throughput::Elements((2 * m.eps_model.step_macs() * bsz) as u64));
        g.bench_function(format!("denoiser step {storage:?}/5 parts"), |b| {
            b.iter(|| {
                t = (t + 1) % m.steps();
                m.eps_model.forward(v, &pool, &x, bsz, t, &slots, &kv, &mut dws, &mut eps)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
