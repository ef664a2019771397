//! After one warm-up request, serving a request performs zero heap allocations and frees
//! (docs/ENGINE.md): a counting global allocator watches every thread during `infer`, for the paper
//! configuration (MiniLM-width text, as the shipped bank) with 5 parts × 2 samples.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use partdex::bank::Bank;
use partdex::config::ModelConfig;
use partdex::engine::{Capacities, Engine, Request};
use partdex::hand::lbs::HandLbs;
use partdex::hand::HandModel;
use partdex::model::{Model, WeightStorage};
use partdex::ModelWeights;

struct Counting;

static ON: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static FREES: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; the counters are plain atomics.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as GlobalAlloc::alloc.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        if ON.load(Ordering::Relaxed) {
            FREES.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as GlobalAlloc::dealloc.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ON.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as GlobalAlloc::realloc.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn infer_does_not_allocate_after_warm_up() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut cfg = ModelConfig::paper();
    cfg.text_dim = 384;
    let w = ModelWeights::synthesize(&cfg, 5, "paper-minilm").unwrap();
    let model =
        Arc::new(Model::new(&w, WeightStorage::F16, partdex_kernels::cpu::detect()).unwrap());
    let bank = Arc::new(Bank::load(&root.join("weights/descriptions-minilm.safetensors")).unwrap());
    let hand = Arc::new(HandLbs::new(
        HandModel::load(&root.join("weights/hand-standin-right.safetensors")).unwrap(),
    ));
    let mut eng =
        Engine::new(model, bank, hand, Capacities { threads: 2, ..Default::default() }).unwrap();
    let pen = partdex::ply::read_ply(&root.join("weights/objects/pen.ply")).unwrap();
    let labels: Vec<&str> = pen.part_labels.iter().map(String::as_str).collect();
    assert_eq!(labels.len(), 5);
    let mask = pen.part_mask.clone().unwrap();
    let mut resp = eng.response();
    let mut req = Request {
        seed: 1,
        samples_per_part: 2,
        lambda: 0.005,
        min_part_points: 64,
        category: "pen",
        task: "use",
        part_labels: &labels,
        points: &pen.points,
        part_mask: &mask,
        refine: partdex::engine::RefineOptions::OFF,
        sampler: partdex::engine::SamplerOptions::PAPER,
    };
    eng.infer(&req, &mut resp).unwrap();
    assert_eq!(resp.candidates.len(), 10);

    // the counter does see allocations on this thread and on others
    ON.store(true, Ordering::SeqCst);
    let probe = std::hint::black_box(vec![1u8; 32]);
    std::thread::spawn(|| drop(std::hint::black_box(vec![2u8; 32]))).join().unwrap();
    ON.store(false, Ordering::SeqCst);
    drop(probe);
    assert!(ALLOCS.load(Ordering::SeqCst) >= 2, "the counting allocator is not in use");

    req.seed = 2;
    ALLOCS.store(0, Ordering::SeqCst);
    FREES.store(0, Ordering::SeqCst);
    ON.store(true, Ordering::SeqCst);
    let r = eng.infer(&req, &mut resp);
    ON.store(false, Ordering::SeqCst);
    r.unwrap();
    assert_eq!(resp.candidates.len(), 10);
    // the plausibility warnings' names and texts are static too
    ON.store(true, Ordering::SeqCst);
    let n = partdex::engine::warning::names(partdex::engine::warning::ALL).count()
        + partdex::engine::warning::describe(resp.warnings | 1).map(str::len).sum::<usize>();
    ON.store(false, Ordering::SeqCst);
    assert!(n > 5);
    assert_eq!(
        (ALLOCS.load(Ordering::SeqCst), FREES.load(Ordering::SeqCst)),
        (0, 0),
        "allocations/frees during infer"
    );
    // nor does the refinement stage, with the default options, every candidate refined and
    // the penetration-aware score (never run before on this engine: no warm-up)
    for refine in [
        partdex::engine::RefineOptions::DEFAULT,
        partdex::engine::RefineOptions {
            iters: 6,
            top: 0,
            score: partdex::engine::Score::PenetrationAware,
            part: partdex::engine::PartRule::MaxE,
            close: false,
        },
        // the closing term on (docs/ENGINE.md, "Refinement")
        partdex::engine::RefineOptions { close: true, ..partdex::engine::RefineOptions::DEFAULT },
        // the part-vote rule alone, unrefined
        partdex::engine::RefineOptions {
            part: partdex::engine::PartRule::Votes,
            ..partdex::engine::RefineOptions::OFF
        },
    ] {
        let refined = Request { refine, ..req };
        ON.store(true, Ordering::SeqCst);
        let r = eng.infer(&refined, &mut resp);
        ON.store(false, Ordering::SeqCst);
        r.unwrap();
        let measured = resp.candidates.iter().any(|c| c.penetration >= 0.0);
        assert_eq!(measured, refine.active(), "{refine:?}: measured only when refining");
        assert_eq!(ALLOCS.load(Ordering::SeqCst), 0, "{refine:?}: allocations");
    }
    // nor do the few-step samplers (docs/MODEL.md, "Samplers"; never run before on this
    // engine), nor a refused sampler
    use partdex::engine::{SamplerKind, SamplerOptions};
    for sampler in [
        SamplerOptions { kind: SamplerKind::Ddim, steps: 10, eta: 0.0 },
        SamplerOptions { kind: SamplerKind::Ddim, steps: 3, eta: 1.0 },
        SamplerOptions { kind: SamplerKind::Ddpm, steps: 7, eta: 0.0 },
        SamplerOptions { kind: SamplerKind::Ddpm, steps: 1000, eta: 0.0 },
    ] {
        let few = Request { sampler, ..req };
        ON.store(true, Ordering::SeqCst);
        let r = eng.infer(&few, &mut resp);
        ON.store(false, Ordering::SeqCst);
        assert_eq!(r.is_ok(), sampler.steps <= 100, "{sampler:?}");
        assert_eq!(ALLOCS.load(Ordering::SeqCst), 0, "{sampler:?}: allocations");
    }
    // an invalid request does not allocate either
    let bad = Request { lambda: -1.0, ..req };
    ON.store(true, Ordering::SeqCst);
    let e = eng.infer(&bad, &mut resp);
    ON.store(false, Ordering::SeqCst);
    assert!(e.is_err());
    assert_eq!(ALLOCS.load(Ordering::SeqCst), 0);
    // nor do an unknown category or task (the bank lookup used to build String errors)
    for (category, task) in [("zeppelin", "use"), ("pen", "juggle")] {
        let unknown = Request { category, task, ..req };
        ON.store(true, Ordering::SeqCst);
        let e = eng.infer(&unknown, &mut resp);
        ON.store(false, Ordering::SeqCst);
        assert!(e.is_err(), "{category}/{task}");
        assert_eq!(ALLOCS.load(Ordering::SeqCst), 0, "{category}/{task}: allocations");
    }
}
