//! Parity with the PyTorch reference (fixtures from tools/make_fixtures.py), for `tiny` and
//! `paper`: every SA layer, F_cat_part and the context within 1e-4·max|ref|; ε̂ of the first step
//! within 1e-4 relative (to max|ref|); then the whole request through the engine.

mod common;

use common::model::{max_err, model, points, request};
use partdex::par::Serial;
use partdex::rng::NormalStream;

fn check(what: &str, got: &[f32], want: &[f32], rel: f32) {
    let (e, m) = max_err(got, want);
    assert!(e <= rel * m.max(1e-6), "{what}: max error {e:e} vs max|ref| {m:e}");
}

fn encoders_text_context_first_step(config: &str) {
    let m = model(config);
    let v = m.isa;
    let (f, req, bank) = request(config);
    let pts = points(&f);
    let gather = |name: &str| -> Vec<[f32; 3]> {
        f.int(name, None).unwrap().iter().map(|&i| pts[i as usize]).collect()
    };

    // encoders, every SA layer
    let mut ws = m.obj_encoder.workspace();
    m.obj_encoder.encode(v, &gather("obj.index"), &m.config.sa_radius, &mut ws);
    for k in 0..m.obj_encoder.layers.len() {
        let xyz = f.f32(&format!("obj.sa.{k}.xyz"), None).unwrap();
        let got: Vec<f32> = (0..ws.xyz[k][0].len())
            .flat_map(|i| [ws.xyz[k][0][i], ws.xyz[k][1][i], ws.xyz[k][2][i]])
            .collect();
        check(&format!("{config} obj sa{k} xyz"), &got, &xyz, 1e-6);
        check(
            &format!("{config} obj sa{k} feat"),
            &ws.feats[k],
            &f.f32(&format!("obj.sa.{k}.feat"), None).unwrap(),
            1e-4,
        );
    }
    let obj_geo = ws.feats.last().unwrap().clone();

    let labels: Vec<String> = req["part_labels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    let variant = req["variant"].as_u64().unwrap() as usize;
    let cat = bank.category("mug", "use", variant).unwrap();
    let mut tws = m.text.workspace();
    let mut kv = m.eps_model.kv_cache(labels.len(), m.max_context());
    let mut ctx = vec![0f32; m.max_context() * m.config.context_dim];
    let cands = f.int("candidates", None).unwrap();
    let status = f.int("status", None).unwrap();
    let mut pws = m.part_encoder().workspace();
    for (n, label) in labels.iter().enumerate() {
        if status[n] != 0 {
            continue;
        }
        m.part_encoder().encode(v, &gather(&format!("part.{n}.index")), m.part_radii(), &mut pws);
        if n == 0 {
            for k in 0..m.part_encoder().layers.len() {
                check(
                    &format!("{config} part0 sa{k} feat"),
                    &pws.feats[k],
                    &f.f32(&format!("part.0.sa.{k}.feat"), None).unwrap(),
                    1e-4,
                );
            }
        }
        let part = bank.part("mug", label, variant).unwrap();
        let mtok = m.context(
            &obj_geo,
            pws.feats.last().unwrap(),
            cat.data,
            cat.tokens,
            part.data,
            part.tokens,
            &mut tws,
            &mut ctx,
        );
        let c = m.config.context_dim;
        let rows = mtok - 2 * m.obj_encoder.out_shape().0;
        assert!(rows > 0);
        let want_fcp = f.f32(&format!("part.{n}.f_cat_part"), None).unwrap();
        check(
            &format!("{config} part{n} F_cat_part"),
            &tws.f_cat_part[..rows * m.config.xattn_dim],
            &want_fcp[..rows * m.config.xattn_dim],
            1e-4,
        );
        let want_ctx = f.f32(&format!("part.{n}.context"), None).unwrap();
        let mask = f.int(&format!("part.{n}.context_mask"), None).unwrap();
        assert_eq!(
            mask.iter().filter(|&&b| b == 1).count(),
            mtok,
            "{config}: valid context tokens"
        );
        check(&format!("{config} part{n} context"), &ctx[..mtok * c], &want_ctx[..mtok * c], 1e-4);
        let mut scratch = vec![0f32; m.eps_model.kv_scratch_len(m.max_context())];
        m.eps_model.fill_kv(v, &ctx, mtok, n, &mut kv, &mut scratch);
    }

    // first denoiser step
    let nc = cands.len() / 2;
    let mut x = vec![0f32; nc * 61];
    let mut z = vec![0f32; nc * 61];
    for c in 0..nc {
        let mut s = NormalStream::candidate(
            req["seed"].as_u64().unwrap(),
            cands[2 * c] as u64,
            cands[2 * c + 1] as u64,
        );
        s.fill(&mut x[c * 61..(c + 1) * 61]);
        s.fill(&mut z[c * 61..(c + 1) * 61]);
    }
    let slots: Vec<usize> = (0..nc).map(|c| cands[2 * c] as usize).collect();
    let mut dws = m.eps_model.workspace(nc, m.max_context(), 1);
    let mut eps = vec![0f32; nc * 61];
    m.eps_model.forward(v, &Serial, &x, nc, 99, &slots, &kv, &mut dws, &mut eps);
    check(&format!("{config} eps_first"), &eps, &f.f32("eps_first", None).unwrap(), 1e-4);
    m.schedule.step(99, &mut x, &eps, &z);
    check(&format!("{config} x_first"), &x, &f.f32("x_first", None).unwrap(), 1e-4);
}

#[test]
fn tiny_components() {
    encoders_text_context_first_step("tiny");
}

#[test]
fn paper_components() {
    encoders_text_context_first_step("paper");
}

fn whole_request(config: &str) {
    use common::model::{engine, OwnedRequest};
    use partdex::engine::PartStatus;
    use partdex::hand::lbs::HandLbs;
    use partdex::hand::HandModel;
    use partdex_kernels::neighbors::RadiusGrid;

    let (f, _, _) = request(config);
    let mut eng = engine(config, 2);
    let req = OwnedRequest::from_fixture(config);
    let mut resp = eng.response();
    req.with(|r| eng.infer(r, &mut resp)).unwrap();
    let status = f.int("status", None).unwrap();
    for (s, want) in resp.parts.iter().zip(&status) {
        assert_eq!(matches!(s, PartStatus::Used { .. }), *want == 0, "{config}: part status {s:?}");
    }
    let cands = f.int("candidates", None).unwrap();
    assert_eq!(resp.candidates.len() * 2, cands.len());
    let want_norm = f.f32("grasp_norm", None).unwrap();
    let m = eng.model();
    for (c, cand) in resp.candidates.iter().enumerate() {
        assert_eq!((cand.part as i64, cand.sample as i64), (cands[2 * c], cands[2 * c + 1]));
        let mut got = [0f32; 61];
        m.normalizer.normalise(&cand.grasp, &mut got);
        let (e, _) = max_err(&got, &want_norm[c * 61..(c + 1) * 61]);
        assert!(e <= 1e-3, "{config}: candidate {c} normalised grasp differs by {e:e}");
    }
    assert_eq!(resp.best as i64, f.int("best", None).unwrap()[0], "{config}: selected candidate");

    // hand model alone on the reference's grasps: vertices within 1e-5 m, joints too
    let hand = HandLbs::new(HandModel::load(&common::fixture("hand-test.safetensors")).unwrap());
    let mut hws = hand.workspace();
    let want_grasp = f.f32("grasp", None).unwrap();
    let want_verts = f.f32("verts", None).unwrap();
    let want_joints = f.f32("joints", None).unwrap();
    let want_e = f.f64("E", None).unwrap();
    let lambda = req.lambda;
    let mut grid = RadiusGrid::with_capacity(hand.surface_len());
    let mut surface = vec![[0f32; 3]; hand.surface_len()];
    let mask = &req.mask;
    for c in 0..resp.candidates.len() {
        let mut verts = vec![[0f32; 3]; 778];
        let mut joints = [[0f32; 3]; 21];
        hand.forward(&want_grasp[c * 61..(c + 1) * 61], &mut hws, &mut verts, &mut joints);
        let flat: Vec<f32> = verts.iter().flatten().copied().collect();
        let (e, _) = max_err(&flat, &want_verts[c * 778 * 3..(c + 1) * 778 * 3]);
        assert!(e <= 1e-5, "{config}: candidate {c} vertices differ by {e:e} m");
        let jflat: Vec<f32> = joints.iter().flatten().copied().collect();
        let (e, _) = max_err(&jflat, &want_joints[c * 63..(c + 1) * 63]);
        assert!(e <= 1e-5, "{config}: candidate {c} joints differ by {e:e} m");
        // E on the reference hand: equal except for points within 1e-6 m of λ
        hand.surface(&verts, &mut surface);
        let n = cands[2 * c] as usize;
        let part: Vec<[f32; 3]> = req
            .points
            .iter()
            .zip(mask)
            .filter(|(_, m)| (*m >> n) & 1 == 1)
            .map(|(p, _)| *p)
            .collect();
        let e_rust =
            partdex::select::consistency(&mut grid, &surface, part.iter().copied(), lambda) as f64;
        let dist = f.f64(&format!("min_dist.{c}"), None).unwrap();
        let near = dist.iter().filter(|d| (**d - lambda as f64).abs() < 1e-6).count() as f64
            / dist.len() as f64;
        assert!(
            (e_rust - want_e[c]).abs() <= near + 1e-6,
            "{config}: candidate {c} E {e_rust} vs {}",
            want_e[c]
        );
        // and the engine's own E, from its own grasps, stays close to the reference's
        assert!(
            (resp.candidates[c].e as f64 - want_e[c]).abs() < 0.05,
            "{config}: engine E of candidate {c}"
        );
    }
}

#[test]
fn tiny_whole_request() {
    whole_request("tiny");
}

#[test]
fn paper_whole_request() {
    whole_request("paper");
}

/// Few-step samplers (docs/MODEL.md, "Samplers"): the engine's answer with each sampler case
/// of the fixture (DDIM η = 0 and strided DDPM at 10 steps, DDIM η = 0.5 at 5) equals the
/// reference's: every normalised grasp within 1e-3, the same selected candidate.
fn few_step_samplers(config: &str) {
    use common::model::{engine, OwnedRequest};
    use partdex::engine::{SamplerKind, SamplerOptions};

    let (f, _, _) = request(config);
    let meta: serde_json::Value = serde_json::from_str(&f.metadata["samplers"]).unwrap();
    let cases = meta.as_array().expect("fixture lists its sampler cases");
    assert_eq!(cases.len(), 3, "{config}: sampler cases");
    let mut eng = engine(config, 2);
    let mut resp = eng.response();
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let mut req = OwnedRequest::from_fixture(config);
        req.sampler = SamplerOptions {
            kind: SamplerKind::from_name(case["kind"].as_str().unwrap()).unwrap(),
            steps: case["steps"].as_u64().unwrap() as usize,
            eta: case["eta"].as_f64().unwrap() as f32,
        };
        req.with(|r| eng.infer(r, &mut resp)).unwrap();
        let want = f.f32(&format!("sampler.{name}.grasp_norm"), None).unwrap();
        assert_eq!(resp.candidates.len() * 61, want.len(), "{config} {name}");
        let m = eng.model();
        for (c, cand) in resp.candidates.iter().enumerate() {
            let mut got = [0f32; 61];
            m.normalizer.normalise(&cand.grasp, &mut got);
            let (e, _) = max_err(&got, &want[c * 61..(c + 1) * 61]);
            assert!(e <= 1e-3, "{config} {name}: candidate {c} normalised grasp differs by {e:e}");
        }
        let best = f.int(&format!("sampler.{name}.best"), None).unwrap()[0];
        assert_eq!(resp.best as i64, best, "{config} {name}: selected candidate");
        // and the paper's grasps differ: the sampler really changed
        let paper = f.f32("grasp_norm", None).unwrap();
        assert!(max_err(&want, &paper).0 > 0.1, "{config} {name}: same as 100 steps");
    }
}

#[test]
fn tiny_few_step_samplers() {
    few_step_samplers("tiny");
}

#[test]
fn paper_few_step_samplers() {
    few_step_samplers("paper");
}

/// Reduced-precision weight storage (f16, bf16; compute stays f32) has its own documented
/// tolerance (docs/ENGINE.md): on `paper`, every final normalised grasp within 2e-3 (f16) /
/// 2e-2 (bf16) max abs of the f32 reference (measured: 7.1e-4 and 5.2e-3).
#[test]
fn reduced_precision_storage_within_its_tolerance() {
    use common::model::{weights, OwnedRequest};
    use partdex::model::{Model, WeightStorage};
    use std::sync::Arc;
    let config = "paper";
    let (f, _, bank) = request(config);
    let w = weights(config);
    let want = f.f32("grasp_norm", None).unwrap();
    for (storage, grasp_tol) in [(WeightStorage::F16, 2e-3f32), (WeightStorage::BF16, 2e-2)] {
        let m = Arc::new(Model::new(&w, storage, partdex_kernels::cpu::detect()).unwrap());
        let hand =
            partdex::hand::HandModel::load(&common::fixture("hand-test.safetensors")).unwrap();
        let mut eng = partdex::engine::Engine::new(
            m.clone(),
            Arc::new(bank.clone()),
            Arc::new(partdex::hand::lbs::HandLbs::new(hand)),
            Default::default(),
        )
        .unwrap();
        let req = OwnedRequest::from_fixture(config);
        let mut resp = eng.response();
        req.with(|r| eng.infer(r, &mut resp)).unwrap();
        let mut worst = 0f32;
        for (c, cand) in resp.candidates.iter().enumerate() {
            let mut g = [0f32; 61];
            m.normalizer.normalise(&cand.grasp, &mut g);
            for i in 0..61 {
                worst = worst.max((g[i] - want[c * 61 + i]).abs());
            }
        }
        eprintln!("{storage:?}: final normalised grasps max abs error {worst:e}");
        assert!(worst <= grasp_tol, "{storage:?}: {worst:e} > {grasp_tol:e}");
        assert_eq!(
            resp.best as i64,
            f.int("best", None).unwrap()[0],
            "{storage:?}: selected candidate"
        );
    }
}
