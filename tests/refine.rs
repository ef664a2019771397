//! The refinement stage (docs/ENGINE.md, "Refinement"): the f64 forward pass equals the hand
//! model's, the analytic vertex Jacobians equal central finite differences, and refinement
//! pushes a penetrating hand out of an object while keeping it on its part.

use std::path::Path;

use partdex::hand::lbs::HandLbs;
use partdex::hand::HandModel;
use partdex::refine::kinematics::{Kinematics, VertexJacobian, N_Q};
use partdex::refine::{RefineWorkspace, Target};
use partdex::rng::Xoshiro256pp;

fn standin() -> HandLbs {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("weights/hand-standin-right.safetensors");
    HandLbs::new(HandModel::load(&p).unwrap())
}

/// A grasp vector with θ uniform in ±`spread` rad, β in ±1, τ in ±5 cm.
fn random_grasp(rng: &mut Xoshiro256pp, spread: f64) -> [f32; 61] {
    let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
    std::array::from_fn(|i| match i {
        0..48 => (u() * spread) as f32,
        48..58 => u() as f32,
        _ => (u() * 0.05) as f32,
    })
}

fn q_of(g: &[f32; 61]) -> [f64; N_Q] {
    std::array::from_fn(|i| g[if i < 48 { i } else { i + 10 }] as f64)
}

#[test]
fn the_f64_forward_pass_equals_the_hand_model() {
    let hand = standin();
    let mut rng = Xoshiro256pp::new(1);
    let (mut ws, mut kin) = (hand.workspace(), Kinematics::new(&hand));
    let mut verts = vec![[0f32; 3]; hand.hand.n_verts];
    let mut joints = [[0f32; 3]; 21];
    for _ in 0..5 {
        let g = random_grasp(&mut rng, 0.8);
        hand.forward(&g, &mut ws, &mut verts, &mut joints);
        kin.set_shape(&hand, &g[48..58]);
        kin.pose(&hand, &q_of(&g));
        for (a, b) in kin.verts.iter().zip(&verts) {
            for c in 0..3 {
                assert!((a[c] - b[c] as f64).abs() < 1e-6, "{a:?} vs {b:?}");
            }
        }
    }
}

#[test]
fn vertex_jacobians_equal_finite_differences() {
    let hand = standin();
    let mut rng = Xoshiro256pp::new(2);
    let mut kin = Kinematics::new(&hand);
    let mut jac: VertexJacobian = [[0.0; N_Q]; 3];
    let nv = hand.hand.n_verts;
    let tips = hand.hand.tip_vertex_ids;
    // the rest pose (small-angle branches), then random poses
    let mut grasps = vec![[0f32; 61]];
    grasps.extend((0..4).map(|_| random_grasp(&mut rng, 1.0)));
    let mut worst = 0f64;
    for g in &grasps {
        kin.set_shape(&hand, &g[48..58]);
        let q = q_of(g);
        kin.pose(&hand, &q);
        // tips, a spread of vertices, and every vertex with a non-zero pose blend shape (so the
        // Jacobian's posedirs term is checked too)
        let posed = (0..nv).filter(|&v| {
            hand.hand.posedirs[3 * v * 135..3 * (v + 1) * 135].iter().any(|x| *x != 0.0)
        });
        let vs: Vec<usize> = tips
            .iter()
            .map(|&t| t as usize)
            .chain([0, 100, 250, 400, nv / 2, nv - 1])
            .chain(posed)
            .collect();
        for &v in &vs {
            kin.pose(&hand, &q);
            kin.jacobian(&hand, v, &mut jac);
            for i in 0..N_Q {
                let h = 1e-6;
                let (mut qp, mut qm) = (q, q);
                qp[i] += h;
                qm[i] -= h;
                kin.pose(&hand, &qp);
                let p = kin.verts[v];
                kin.pose(&hand, &qm);
                let m = kin.verts[v];
                for c in 0..3 {
                    let fd = (p[c] - m[c]) / (2.0 * h);
                    let err = (fd - jac[c][i]).abs();
                    worst = worst.max(err);
                    assert!(err < 1e-6, "vertex {v} param {i} coord {c}: fd {fd} vs {}", jac[c][i]);
                }
            }
        }
    }
    assert!(worst > 0.0);
    assert!(
        (0..nv)
            .any(|v| hand.hand.posedirs[3 * v * 135..3 * (v + 1) * 135].iter().any(|x| *x != 0.0)),
        "the stand-in has pose blend shapes to check"
    );
}

/// A slab of points (2 mm grid in x and z over 8 cm × 8 cm around `centre`, 5 layers from
/// `y_top` down 2 cm): below the stand-in's palm, which faces −y.
fn slab(centre: [f32; 3], y_top: f32) -> Vec<[f32; 3]> {
    let mut pts = Vec::new();
    for i in 0..40 {
        for j in 0..40 {
            for k in 0..5 {
                pts.push([
                    centre[0] - 0.04 + 0.002 * i as f32,
                    y_top - 0.005 * k as f32,
                    centre[2] - 0.04 + 0.002 * j as f32,
                ]);
            }
        }
    }
    pts
}

#[test]
fn refinement_pushes_a_penetrating_hand_out_and_keeps_it_on_the_part() {
    let hand = standin();
    let (mut ws, mut rw) = (hand.workspace(), RefineWorkspace::new(&hand, 8192));
    let mut verts = vec![[0f32; 3]; hand.hand.n_verts];
    let mut joints = [[0f32; 3]; 21];
    let mut g = [0f32; 61];
    hand.forward(&g, &mut ws, &mut verts, &mut joints);
    // a slab under the palm, its top 8 mm above the palm's lower surface: the hand sits in it
    let c = partdex::engine::warning::centroid(&verts);
    let y_low = verts
        .iter()
        .filter(|v| (v[0] - c[0]).abs() < 0.02 && (v[2] - c[2]).abs() < 0.02)
        .map(|v| v[1])
        .fold(f32::INFINITY, f32::min);
    let pts = slab(c, y_low + 0.008);
    let part: Vec<u32> = (0..pts.len() as u32).collect();
    let target = Target { points: &pts, part: &part };
    let before = rw.measure(&hand, &verts, &target);
    assert!(before.penetration > 0.005, "{before:?}");
    let taken = rw.refine(&hand, &mut g, &target, 16);
    assert!(taken > 0);
    hand.forward(&g, &mut ws, &mut verts, &mut joints);
    let after = rw.measure(&hand, &verts, &target);
    assert!(after.penetration < 0.3 * before.penetration, "{before:?} -> {after:?}");
    assert!(after.contact < 0.005, "the hand left its part: {after:?}");
    // deterministic: the same input refines to the same bits
    let mut g2 = [0f32; 61];
    rw.refine(&hand, &mut g2, &target, 16);
    assert_eq!(g.map(f32::to_bits), g2.map(f32::to_bits));
}

/// End to end on the shipped model: for the mug's `use` and `hold`, the default refinement's
/// answer penetrates less than the unrefined answer (both measured by the engine), lies on the
/// same part, and still touches it.
#[test]
fn the_shipped_engine_refines_its_answer_out_of_the_mug() {
    use partdex::engine::{RefineOptions, Score};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut eng = shipped_engine();
    let pc = partdex::ply::read_ply(&root.join("weights/objects/mug.ply")).unwrap();
    let obj = pc.object(None).unwrap();
    let mut resp = eng.response();
    for task in ["use", "hold"] {
        let params = |refine| seed0_params(4, refine);
        // unrefined answer under the default part rule, measured (iters 0 + the
        // penetration-aware score measures the top)
        let part = RefineOptions::DEFAULT.part;
        let raw_options = RefineOptions { part, ..RefineOptions::OFF };
        eng.infer(&obj.request(task, params(raw_options)), &mut resp).unwrap();
        let raw = *resp.best_candidate().unwrap();
        let measure =
            RefineOptions { iters: 0, top: 0, score: Score::PenetrationAware, part, close: false };
        eng.infer(&obj.request(task, params(measure)), &mut resp).unwrap();
        let raw_m = resp.candidates.iter().find(|c| (c.part, c.sample) == (raw.part, raw.sample));
        let raw_pen = raw_m.unwrap().penetration;
        eng.infer(&obj.request(task, params(RefineOptions::DEFAULT)), &mut resp).unwrap();
        let best = *resp.best_candidate().unwrap();
        assert!(best.refined > 0, "{task}: {best:?}");
        assert_eq!(best.part, raw.part, "{task}: refinement keeps the selected part");
        assert!(best.penetration < 0.5 * raw_pen, "{task}: {raw_pen} -> {}", best.penetration);
        assert_eq!(best.contact, 0.0, "{task}: the refined hand touches its part");
    }
}

/// The request settings of `once`'s seed-0 request with `samples` per part and `refine`
/// (default λ and part size, the paper's sampler).
fn seed0_params(
    samples: usize,
    refine: partdex::engine::RefineOptions,
) -> partdex::object::RequestParams {
    partdex::object::RequestParams {
        seed: 0,
        samples_per_part: samples,
        lambda: 0.005,
        min_part_points: 64,
        refine,
        sampler: partdex::engine::SamplerOptions::PAPER,
    }
}

/// The 30 shipped sample objects (`weights/objects/*.ply`), in name order.
fn shipped_samples() -> Vec<std::path::PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut dir: Vec<_> = std::fs::read_dir(root.join("weights/objects"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ply"))
        .collect();
    dir.sort();
    dir
}

/// The shipped model, bank and stand-in hand, weights in f32.
fn shipped_engine() -> partdex::engine::Engine {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = partdex::files::EngineFiles {
        weights: root.join(partdex::files::DEFAULT_WEIGHTS).display().to_string(),
        bank: root.join("weights/descriptions-minilm.safetensors"),
        hand: root.join("weights/hand-standin-right.safetensors"),
        storage: partdex::model::WeightStorage::F32,
        caps: partdex::engine::Capacities::default(),
        allow_encoder_mismatch: false,
    };
    partdex::files::load_engine(&files).unwrap()
}

/// The penetration-aware choice among the refined candidates does not give up contact: on every
/// shipped sample object (`once --task use`'s request: seed 0, 8 samples per part, default
/// refinement), when a measured candidate has E > 0 the answer has E > 0. Before the fix the
/// shipped scissors with piece 6, the default model then (three of the chosen part's four refined
/// candidates with E = 0, the fourth with E = 0.32 at 6.7 mm) got a hand 2 cm off the part,
/// flagged `no_contact`, and so did `trigger_sprayer.ply` (docs/RESULTS.md, "Piece 6, the default
/// from 2026-12-17 to 2026-12-21"; the rule: docs/ENGINE.md, "Refinement").
#[test]
fn the_penetration_aware_choice_keeps_a_hand_that_touches_its_part() {
    use partdex::engine::{RefineOptions, Score};
    let mut eng = shipped_engine();
    let mut resp = eng.response();
    let params = seed0_params(8, RefineOptions::DEFAULT);
    assert_eq!(RefineOptions::DEFAULT.score, Score::PenetrationAware);
    let dir = shipped_samples();
    let mut mixed = Vec::new();
    for path in &dir {
        let pc = partdex::ply::read_ply(path).unwrap();
        let obj = pc.object(None).unwrap();
        eng.infer(&obj.request("use", params), &mut resp).unwrap();
        let best = *resp.best_candidate().unwrap();
        // the measured candidates, among which the answer is chosen
        let refined: Vec<_> = resp.candidates.iter().filter(|c| c.penetration >= 0.0).collect();
        assert!(refined.iter().all(|c| c.part == best.part), "{path:?}: {refined:?}");
        if refined.iter().any(|c| c.e > 0.0) {
            assert!(best.e > 0.0, "{path:?}: {best:?} among {refined:?}");
            assert_eq!(resp.warnings & partdex::engine::warning::NO_CONTACT, 0, "{path:?}");
            if refined.iter().any(|c| c.e == 0.0) {
                mixed.push(path.file_name().unwrap().to_string_lossy().into_owned());
            }
        }
    }
    assert_eq!(dir.len(), 30);
    // the case the fix is about occurs with the shipped model: refined hands with E = 0 beside
    // one with E > 0 (observed with piece 9, the default since 2026-12-22, and with pieces 7
    // and 8, where the bottle, pliers and three trigger sprayers were among them; with piece 6,
    // the model the fix was made on, the scissors among others)
    assert!(!mixed.is_empty(), "no object has the mixed case any more: {mixed:?}");
}

/// The answer's part is the part rule's choice on the raw candidates, end to end through the
/// engine: on every shipped sample object (seed 0, 8 samples per part) the unrefined answer is
/// `select` (max E) or `select_part_votes` over the response's raw E, and the default refined
/// answer stays on the votes' part. Where the two rules choose different parts (the shipped pens:
/// the nib's single best sample against the grip's votes) the requests differ only in the rule.
#[test]
fn the_answer_s_part_is_the_part_rule_s_choice_on_the_raw_candidates() {
    use partdex::engine::{PartRule, RefineOptions};
    use partdex::select::{select, select_part_votes};
    let mut eng = shipped_engine();
    let mut resp = eng.response();
    let k = 8;
    let params = |refine| seed0_params(k, refine);
    assert_eq!(RefineOptions::DEFAULT.part, PartRule::Votes);
    assert_eq!(RefineOptions::OFF.part, PartRule::MaxE);
    let dir = shipped_samples();
    let mut differ = Vec::new();
    for path in &dir {
        let pc = partdex::ply::read_ply(path).unwrap();
        let obj = pc.object(None).unwrap();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let votes_raw = RefineOptions { part: PartRule::Votes, ..RefineOptions::OFF };
        eng.infer(&obj.request("use", params(votes_raw)), &mut resp).unwrap();
        let e: Vec<f32> = resp.candidates.iter().map(|c| c.e).collect();
        let by_votes = select_part_votes(&e, k).unwrap();
        assert_eq!(resp.best, by_votes, "{name}: votes over the raw E");
        let votes_part = resp.candidates[by_votes].part;
        eng.infer(&obj.request("use", params(RefineOptions::OFF)), &mut resp).unwrap();
        let raw: Vec<f32> = resp.candidates.iter().map(|c| c.e).collect();
        assert_eq!(raw, e, "{name}: the same raw candidates");
        assert_eq!(resp.best, select(&e).unwrap(), "{name}: max E over the raw E");
        let max_part = resp.candidates[resp.best].part;
        eng.infer(&obj.request("use", params(RefineOptions::DEFAULT)), &mut resp).unwrap();
        let best = resp.best_candidate().unwrap();
        assert_eq!(best.part, votes_part, "{name}: the refined answer stays on the votes' part");
        // and refined under the paper's rule, on the max-E part
        let max_refined = RefineOptions { part: PartRule::MaxE, ..RefineOptions::DEFAULT };
        eng.infer(&obj.request("use", params(max_refined)), &mut resp).unwrap();
        let best = resp.best_candidate().unwrap();
        assert_eq!(best.part, max_part, "{name}: the refined answer stays on the max-E part");
        if max_part != votes_part {
            differ.push(name);
        }
    }
    // the rules are not the same rule on these objects (else the test could not tell them apart)
    assert!(!differ.is_empty(), "no shipped object where max E and votes choose differently");
}

/// Refinement never takes a hand off its part (docs/ENGINE.md, "Refinement", "Keeping the
/// raw grasp"): on every shipped sample object (`once --task use`'s request: seed 0, 8 samples
/// per part), under both scores, no measured candidate whose raw hand touches its part (E > 0)
/// ends with E = 0; such a candidate keeps its raw grasp. Before the fix the shipped kettle's
/// `use` (piece 9) had one raw handle sample touching the handle (E = 0.011) that refinement
/// moved off it (E = 0, 7 mm away), and the answer, a penetration-free hand 2 cm off the handle,
/// was flagged `no_contact` (docs/results/record.md, "The default model").
#[test]
fn refinement_never_takes_a_hand_off_its_part() {
    use partdex::engine::{RefineOptions, Score};
    let mut eng = shipped_engine();
    let mut resp = eng.response();
    let (mut kept_raw, mut moved) = (Vec::new(), [0usize; 2]);
    let measure_only = RefineOptions { iters: 0, ..RefineOptions::DEFAULT };
    let by_e = RefineOptions { score: Score::Consistency, ..RefineOptions::DEFAULT };
    for path in &shipped_samples() {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let pc = partdex::ply::read_ply(path).unwrap();
        let obj = pc.object(None).unwrap();
        eng.infer(&obj.request("use", seed0_params(8, measure_only)), &mut resp).unwrap();
        let raw = resp.candidates.clone();
        for (o, options) in [RefineOptions::DEFAULT, by_e].into_iter().enumerate() {
            eng.infer(&obj.request("use", seed0_params(8, options)), &mut resp).unwrap();
            for (c, r) in resp.candidates.iter().zip(&raw) {
                assert_eq!((c.part, c.sample), (r.part, r.sample), "{name}");
                assert_eq!(c.penetration >= 0.0, r.penetration >= 0.0, "{name}: the same top");
                if c.penetration < 0.0 {
                    continue;
                }
                if r.e > 0.0 {
                    assert!(c.e > 0.0, "{name}: {c:?} off its part, raw {r:?}");
                }
                if c.refined > 0 {
                    moved[o] += 1;
                } else if c.grasp == r.grasp && r.e > 0.0 {
                    // a raw grasp kept reports the raw hand: its E and its measures
                    let kept = (c.e, c.penetration, c.contact);
                    assert_eq!(kept, (r.e, r.penetration, r.contact), "{name}: {c:?}");
                    kept_raw.push(format!("{name} {}:{}", c.part, c.sample));
                }
            }
            if name == "kettle.ply" && options.score == Score::PenetrationAware {
                let best = resp.best_candidate().unwrap();
                assert!(best.e > 0.0, "the kettle's answer touches its handle: {best:?}");
                assert_eq!(resp.warnings & partdex::engine::warning::NO_CONTACT, 0);
                // it is the raw grasp of the one handle sample that touched the handle
                let raw_best = raw.iter().find(|r| (r.part, r.sample) == (best.part, best.sample));
                assert_eq!((best.refined, Some(best.grasp)), (0, raw_best.map(|r| r.grasp)));
            }
        }
    }
    // refinement still moves most measured candidates under each score (30 objects × 4 = 120):
    // the guard is not "keep the raw grasp whenever its E is higher", which left the
    // consistency score's refinement nearly a no-op (docs/results/record.md, "Keeping the raw grasp")
    for (score, n) in ["penetration-aware", "consistency"].iter().zip(moved) {
        assert!(n > 60, "{score}: only {n} of 120 measured candidates refined");
    }
    eprintln!("raw grasps kept with E > 0: {kept_raw:?}; refined per score: {moved:?}");
}

/// The closing term (docs/ENGINE.md, "Refinement"): a finger 2 cm from the object and off it is
/// pulled onto it with the term on, and stays where it is with it off.
#[test]
fn the_closing_term_pulls_a_near_finger_onto_the_object() {
    let hand = standin();
    let (mut ws, mut rw) = (hand.workspace(), RefineWorkspace::new(&hand, 8192));
    let mut verts = vec![[0f32; 3]; hand.hand.n_verts];
    let mut joints = [[0f32; 3]; 21];
    let flat = [0f32; 61];
    hand.forward(&flat, &mut ws, &mut verts, &mut joints);
    // a 2 cm patch 2 cm in front of (−y, the palm's side) the index fingertip
    let tip = verts[hand.hand.tip_vertex_ids[1] as usize];
    let mut pts = Vec::new();
    for i in 0..11 {
        for j in 0..11 {
            let (dx, dz) = (0.002 * i as f32 - 0.01, 0.002 * j as f32 - 0.01);
            pts.push([tip[0] + dx, tip[1] - 0.02, tip[2] + dz]);
        }
    }
    let part: Vec<u32> = (0..pts.len() as u32).collect();
    let target = Target { points: &pts, part: &part };
    let gap = |g: &[f32; 61], ws: &mut partdex::hand::lbs::HandWorkspace| {
        let (mut v, mut j) = (vec![[0f32; 3]; hand.hand.n_verts], [[0f32; 3]; 21]);
        hand.forward(g, ws, &mut v, &mut j);
        let t = v[hand.hand.tip_vertex_ids[1] as usize];
        pts.iter()
            .map(|p| ((p[0] - t[0]).powi(2) + (p[1] - t[1]).powi(2) + (p[2] - t[2]).powi(2)).sqrt())
            .fold(f32::INFINITY, f32::min)
    };
    assert!((gap(&flat, &mut ws) - 0.02).abs() < 1e-3);
    let mut off = flat;
    rw.set_closing(false);
    rw.refine(&hand, &mut off, &target, 16);
    assert_eq!(off.map(f32::to_bits), flat.map(f32::to_bits), "nothing pulls without the term");
    let mut on = flat;
    rw.set_closing(true);
    let taken = rw.refine(&hand, &mut on, &target, 16);
    let after = gap(&on, &mut ws);
    assert!(taken > 0 && after < 0.01, "the index tip is still {after} m away");
    // the flexion did it, not a translation of the whole hand
    assert!((on[58..61].iter().map(|t| t * t).sum::<f32>()).sqrt() < 0.01, "{:?}", &on[58..61]);
}

/// The closure measure on the stand-in (docs/MODEL.md, "Closure"): a patch touching the index
/// fingertip from the palm's side is one contact pushing from one side (residual at least 1),
/// and an object out of reach has none.
#[test]
fn the_closure_of_one_fingertip_on_a_patch_is_one_sided() {
    use partdex::select::closure::ClosureWorkspace;
    let hand = standin();
    let mut ws = hand.workspace();
    let mut verts = vec![[0f32; 3]; hand.hand.n_verts];
    let mut joints = [[0f32; 3]; 21];
    hand.forward(&[0f32; 61], &mut ws, &mut verts, &mut joints);
    let tip = verts[hand.hand.tip_vertex_ids[1] as usize];
    let patch = |dy: f32| -> Vec<[f32; 3]> {
        (0..25)
            .map(|i| {
                [tip[0] + 0.001 * (i % 5) as f32, tip[1] + dy, tip[2] + 0.001 * (i / 5) as f32]
            })
            .collect()
    };
    let mut cw = ClosureWorkspace::new(&hand, 1024);
    let near = cw.measure(&hand, &verts, &patch(-0.004));
    assert!(near.contacts >= 1, "{near:?}");
    assert!(near.residual.is_some_and(|r| r >= 0.99), "{near:?}");
    assert_eq!(cw.measure(&hand, &verts, &patch(-0.05)).residual, None);
}
