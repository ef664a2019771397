//! Kernels at the paper configuration's real shapes; throughput in FLOP (GEMM, attention) or
//! elements. `hot` runs on cache-resident data; the GEMM `cold` case cycles through enough
//! weight copies (≥ 256 MB) that each call streams its weights from memory. `faer` rows run
//! `faer::linalg::matmul::matmul` (single-threaded, as each of the engine's GEMM calls is) on
//! the same shapes and f32 data beside the own GEMM: the numbers behind docs/DECISIONS.md's
//! "faer not used" for the model's products.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use partdex_kernels::attention::attend;
use partdex_kernels::ball_query::ball_query;
use partdex_kernels::cpu::detect;
use partdex_kernels::fps::fps;
use partdex_kernels::gemm::{Epilogue, PackedLinear, Storage};
use partdex_kernels::norm::group_norm;

fn vals(n: usize, s: u32) -> Vec<f32> {
    (0..n)
        .map(|i| {
            ((i as u32).wrapping_mul(2654435761).wrapping_add(s) >> 9) as f32 / 4194304.0 - 1.0
        })
        .collect()
}

fn gemm(c: &mut Criterion) {
    let v = detect();
    let mut g = c.benchmark_group("gemm");
    g.sample_size(20).measurement_time(std::time::Duration::from_secs(2));
    // (rows, k, n): denoiser layers at B candidates, and an encoder tile (512 grouped rows)
    for &(m, k, n, label) in &[
        (1, 512, 512, "B1 512x512"),
        (5, 512, 512, "B5 512x512"),
        (16, 512, 512, "B16 512x512"),
        (32, 512, 512, "B32 512x512"),
        (5, 512, 2048, "B5 ff1 512x2048"),
        (5, 1024, 512, "B5 ff2 1024x512"),
        (512, 131, 64, "encoder SA2 tile 131x64"),
        (512, 259, 128, "encoder SA3 tile 259x128"),
    ] {
        for storage in [Storage::F32, Storage::BF16, Storage::F16] {
            let lin = PackedLinear::new(&vals(n * k, 3), n, k, Some(&vals(n, 4)), storage);
            let x = vals(m * k, 5);
            let mut out = vec![0f32; m * n];
            g.throughput(Throughput::Elements((2 * m * k * n) as u64));
            g.bench_with_input(
                BenchmarkId::new(format!("{label} hot"), format!("{storage:?}")),
                &(),
                |b, _| b.iter(|| lin.forward(v, &x, k, m, &mut out, n, Epilogue::None)),
            );
        }
        // faer on the same product: x (m × k, row-major) · Wᵀ (W n × k row-major = Wᵀ k × n
        // column-major), into out (m × n, row-major), without the bias (faer has no epilogue;
        // the own kernel adds it in the same pass)
        let (w, x) = (vals(n * k, 3), vals(m * k, 5));
        let mut out = vec![0f32; m * n];
        g.throughput(Throughput::Elements((2 * m * k * n) as u64));
        g.bench_with_input(BenchmarkId::new(format!("{label} hot"), "faer F32"), &(), |b, _| {
            b.iter(|| {
                let lhs = faer::MatRef::from_row_major_slice(&x, m, k);
                let rhs = faer::MatRef::from_column_major_slice(&w, k, n);
                let dst = faer::MatMut::from_row_major_slice_mut(&mut out, m, n);
                faer::linalg::matmul::matmul(
                    dst,
                    faer::Accum::Replace,
                    lhs,
                    rhs,
                    1.0,
                    faer::Par::Seq,
                );
            })
        });
    }
    // cold: stream weights from memory
    let (m, k, n) = (5, 512, 512);
    let copies: Vec<PackedLinear> =
        (0..256).map(|i| PackedLinear::new(&vals(n * k, i), n, k, None, Storage::F32)).collect();
    let x = vals(m * k, 5);
    let mut out = vec![0f32; m * n];
    let mut i = 0;
    g.throughput(Throughput::Bytes((k * n * 4) as u64));
    g.bench_function("B5 512x512 cold F32 (bytes/s of weights)", |b| {
        b.iter(|| {
            i = (i + 1) % copies.len();
            copies[i].forward(v, &x, k, m, &mut out, n, Epilogue::None)
        })
    });
    g.finish();
}

fn others(c: &mut Criterion) {
    let v = detect();
    let mut g = c.benchmark_group("kernels");
    g.sample_size(20).measurement_time(std::time::Duration::from_secs(2));
    let (heads, dh, m) = (8, 64, 232);
    let (q, kt, vv) = (vals(heads * dh, 1), vals(heads * dh * m, 2), vals(heads * m * dh, 3));
    let (mut sc, mut out) = (vec![0f32; m], vec![0f32; heads * dh]);
    g.throughput(Throughput::Elements((4 * heads * dh * m) as u64));
    g.bench_function("attention 1 query x 232 keys, 8x64", |b| {
        b.iter(|| attend(v, &q, &kt, &vv, heads, dh, m, m, 0.125, &mut sc, &mut out))
    });
    let x = vals(16 * 512, 4);
    let (gm, bt) = (vals(512, 5), vals(512, 6));
    let mut y = vec![0f32; 16 * 512];
    g.throughput(Throughput::Elements(16 * 512));
    g.bench_function("group_norm+silu 16x512", |b| {
        b.iter(|| group_norm(v, &x, &mut y, 16, 512, 32, &gm, &bt, 1e-5, true))
    });
    let (px, py, pz) = (vals(2048, 7), vals(2048, 8), vals(2048, 9));
    let mut dist = vec![0f32; 2048];
    let mut idx = vec![0u32; 1024];
    g.throughput(Throughput::Elements(2048 * 1024));
    g.bench_function("fps 2048 -> 1024", |b| b.iter(|| fps(v, &px, &py, &pz, &mut dist, &mut idx)));
    // the first 1024 points as centres; r² = 0.1 in the [-1, 1)³ cloud holds ≈ 32 points
    let mut nbr = vec![0u32; 1024 * 32];
    let (cx, cy, cz) = (&px[..1024], &py[..1024], &pz[..1024]);
    g.bench_function("ball query 2048 points, 1024 centres x 32", |b| {
        b.iter(|| ball_query(v, &px, &py, &pz, cx, cy, cz, 0.1, 32, &mut nbr))
    });
    g.finish();
}

/// Stream read of a buffer the size of the denoiser's live f32 weights (54.8 MB), one thread
/// and two: the memory bandwidth the small-batch denoiser step is held against.
fn stream(c: &mut Criterion) {
    let n = 13_690_000usize;
    let buf = vals(n, 11);
    let sum = |x: &[f32]| {
        let mut lanes = [0f32; 16];
        for ch in x.chunks_exact(16) {
            for l in 0..16 {
                lanes[l] += ch[l];
            }
        }
        lanes.iter().sum::<f32>()
    };
    let mut g = c.benchmark_group("stream");
    g.sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    g.throughput(Throughput::Bytes((n * 4) as u64));
    g.bench_function("read 54.8 MB, 1 thread", |b| b.iter(|| std::hint::black_box(sum(&buf))));
    g.bench_function("read 54.8 MB, 2 threads", |b| {
        b.iter(|| {
            let (a, bb) = buf.split_at(n / 2);
            std::thread::scope(|s| {
                let h = s.spawn(|| sum(a));
                let x = sum(bb);
                std::hint::black_box(x + h.join().unwrap())
            })
        })
    });
    // a buffer that would fit the 35.8 MiB L3 of the 2026-12-17 VM: if the shared L3 held the
    // weights between steps, this would read much faster than the 54.8 MB rows
    let small = &buf[..4_000_000];
    g.throughput(Throughput::Bytes((small.len() * 4) as u64));
    g.bench_function("read 16 MB, 2 threads", |b| {
        b.iter(|| {
            let (a, bb) = small.split_at(small.len() / 2);
            std::thread::scope(|s| {
                let h = s.spawn(|| sum(a));
                let x = sum(bb);
                std::hint::black_box(x + h.join().unwrap())
            })
        })
    });
    g.finish();
}

/// FMA throughput of one core on registers only (AVX-512: 12 independent 16-lane chains), the
/// arithmetic ceiling the GEMM rows are read against. Skipped without AVX-512.
fn fma_peak(c: &mut Criterion) {
    #[cfg(target_arch = "x86_64")]
    {
        if detect() != partdex_kernels::cpu::Isa::Avx512 {
            return;
        }
        const ITERS: usize = 100_000;
        #[target_feature(enable = "avx512f")]
        fn chains(x: f32) -> f32 {
            use std::arch::x86_64::*;
            let m = _mm512_set1_ps(0.999_999);
            let mut a = [_mm512_set1_ps(x); 12];
            for _ in 0..ITERS {
                for v in a.iter_mut() {
                    *v = _mm512_fmadd_ps(*v, m, m);
                }
            }
            let mut s = _mm512_setzero_ps();
            for v in a {
                s = _mm512_add_ps(s, v);
            }
            _mm512_reduce_add_ps(s)
        }
        let mut g = c.benchmark_group("fma peak");
        g.sample_size(20).measurement_time(std::time::Duration::from_secs(2));
        g.throughput(Throughput::Elements((ITERS * 12 * 16 * 2) as u64));
        g.bench_function("avx512 1 thread (FLOP/s)", |b| {
            // SAFETY: the CPU has AVX-512F (checked above).
            b.iter(|| std::hint::black_box(unsafe { chains(std::hint::black_box(1.0)) }))
        });
        g.finish();
    }
}

criterion_group!(benches, gemm, others, stream, fma_peak);
criterion_main!(benches);
