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
    let v = m.variant;
    let (f, req, bank) = request(config);
    let pts = points(&f);
    let gather = |name: &str| -> Vec<[f32; 3]> { f.int(name, None).unwrap().iter().map(|&i| pts[i as usize]).collect() };

    // encoders, every SA layer
    let mut ws = m.obj_encoder.workspace();
    m.obj_encoder.encode(v, &gather("obj.index"), &mut ws);
    for k in 0..m.obj_encoder.layers.len() {
        let xyz = f.f32(&format!("obj.sa.{k}.xyz"), None).unwrap();
        let got: Vec<f32> = (0..ws.xyz[k][0].len()).flat_map(|i| [ws.xyz[k][0][i], ws.xyz[k][1][i], ws.xyz[k][2][i]]).collect();
        check(&format!("{config} obj sa{k} xyz"), &got, &xyz, 1e-6);
        check(&format!("{config} obj sa{k} feat"), &ws.feats[k], &f.f32(&format!("obj.sa.{k}.feat"), None).unwrap(), 1e-4);
    }
    let obj_geo = ws.feats.last().unwrap().clone();

    let labels: Vec<String> = req["part_labels"].as_array().unwrap().iter().map(|s| s.as_str().unwrap().to_string()).collect();
    let variant = req["variant"].as_u64().unwrap() as usize;
    let cat = bank.category("mug", "use", variant).unwrap();
    let mut tws = m.text.workspace();
    let mut kv = m.eps.kv_cache(labels.len(), m.max_context());
    let mut ctx = vec![0f32; m.max_context() * m.config.context_dim];
    let cands = f.int("candidates", None).unwrap();
    let status = f.int("status", None).unwrap();
    let mut pws = m.part_encoder().workspace();
    for (n, label) in labels.iter().enumerate() {
        if status[n] != 0 {
            continue;
        }
        m.part_encoder().encode(v, &gather(&format!("part.{n}.index")), &mut pws);
        if n == 0 {
            for k in 0..m.part_encoder().layers.len() {
                check(&format!("{config} part0 sa{k} feat"), &pws.feats[k], &f.f32(&format!("part.0.sa.{k}.feat"), None).unwrap(), 1e-4);
            }
        }
        let part = bank.part("mug", label, variant).unwrap();
        let mtok = m.context(&obj_geo, pws.feats.last().unwrap(), cat.data, cat.tokens, part.data, part.tokens, &mut tws, &mut ctx);
        let c = m.config.context_dim;
        let rows = mtok - 2 * m.obj_encoder.out_shape().0;
        assert!(rows > 0);
        let want_fcp = f.f32(&format!("part.{n}.f_cat_part"), None).unwrap();
        check(&format!("{config} part{n} F_cat_part"), &tws.f_cat_part[..rows * m.config.xattn_dim], &want_fcp[..rows * m.config.xattn_dim], 1e-4);
        let want_ctx = f.f32(&format!("part.{n}.context"), None).unwrap();
        let mask = f.int(&format!("part.{n}.context_mask"), None).unwrap();
        assert_eq!(mask.iter().filter(|&&b| b == 1).count(), mtok, "{config}: valid context tokens");
        check(&format!("{config} part{n} context"), &ctx[..mtok * c], &want_ctx[..mtok * c], 1e-4);
        m.eps.fill_kv(v, &ctx, mtok, n, &mut kv);
    }

    // first denoiser step
    let nc = cands.len() / 2;
    let mut x = vec![0f32; nc * 61];
    let mut z = vec![0f32; nc * 61];
    for c in 0..nc {
        let mut s = NormalStream::candidate(req["seed"].as_u64().unwrap(), cands[2 * c] as u64, cands[2 * c + 1] as u64);
        s.fill(&mut x[c * 61..(c + 1) * 61]);
        s.fill(&mut z[c * 61..(c + 1) * 61]);
    }
    let slots: Vec<usize> = (0..nc).map(|c| cands[2 * c] as usize).collect();
    let mut dws = m.eps.workspace(nc, m.max_context(), 1);
    let mut eps = vec![0f32; nc * 61];
    m.eps.forward(v, &Serial, &x, nc, 99, &slots, &kv, &mut dws, &mut eps);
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
