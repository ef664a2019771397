//! `partdex-infer inspect` on real files written by tools/export.py and tools/make_fixtures.py.

mod common;

use std::process::Command;

fn inspect(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_partdex-infer"))
        .arg("inspect")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn inspect_model_prints_metadata_and_tensor_table() {
    let p = common::fixture("tiny-bf16.safetensors");
    let (ok, out, _) = inspect(&[p.to_str().unwrap()]);
    assert!(ok);
    assert!(out.contains("kind        model"));
    assert!(out.contains("validation  ok: 218 tensors"));
    assert!(out.contains("format           partdex/1"));
    assert!(out.contains("trained_on       untrained, seeded init"));
    let row =
        out.lines().find(|l| l.trim_start().starts_with("eps_model.time_embed.0.weight")).unwrap();
    assert!(row.contains("bf16") && row.contains("[256, 128]"), "{row}");
    assert!(out.contains("218 tensors"));
}

#[test]
fn inspect_json_and_other_kinds() {
    let p = common::fixture("tiny-f32.safetensors");
    let (ok, out, _) = inspect(&[p.to_str().unwrap(), "--json"]);
    assert!(ok);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["kind"], "model");
    assert_eq!(v["metadata"]["model_id"], "tiny-synth-s1");
    assert_eq!(v["tensors"].as_array().unwrap().len(), 218);

    let (ok, out, _) = inspect(&[common::fixture("hand-test.safetensors").to_str().unwrap()]);
    assert!(ok && out.contains("kind        hand") && out.contains("v_template"));
    let (ok, out, _) = inspect(&[common::fixture("tiny-bank.safetensors").to_str().unwrap()]);
    assert!(ok && out.contains("kind        bank") && out.contains("cat/mug/use/0"));
}

#[test]
fn inspect_reports_invalid_model_and_refuses_non_safetensors() {
    let mut parts = common::Parts::read(&common::fixture("tiny-f32.safetensors"));
    let i = parts.find("cond_proj.bias");
    parts.tensors.remove(i);
    let p = common::scratch_dir("inspect-invalid").join("broken.safetensors");
    parts.write(&p);
    let o =
        Command::new(env!("CARGO_BIN_EXE_partdex-infer")).arg("inspect").arg(&p).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    // an INVALID file is reported in full, then exits 2 (unreadable files exit 1)
    assert_eq!(o.status.code(), Some(partdex::inspect::EXIT_INVALID as i32));
    assert!(out.contains("INVALID") && out.contains("cond_proj.bias"), "{out}");

    let q = p.with_file_name("garbage.safetensors");
    std::fs::write(&q, b"garbage").unwrap();
    let (ok, _, err) = inspect(&[q.to_str().unwrap()]);
    assert!(!ok && err.contains("not a valid safetensors file"), "{err}");
    let o =
        Command::new(env!("CARGO_BIN_EXE_partdex-infer")).arg("inspect").arg(&q).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
}

fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `partdex-infer once weights/objects/mug.ply --task use ARGS…` in the project root.
fn once_mug_use(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_partdex-infer"))
        .current_dir(root())
        .args(["once", "weights/objects/mug.ply", "--task", "use"])
        .args(args)
        .env("PARTDEX_LOG", "error")
        .output()
        .unwrap()
}

#[test]
fn once_on_a_shipped_object_prints_json_and_writes_meshes_and_picture() {
    // the README's main job, on the shipped defaults
    let out = common::scratch_dir("once");
    let o = once_mug_use(&["--seed", "3", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["category"], "mug");
    assert_eq!(v["model_id"], partdex::files::DEFAULT_MODEL_ID);
    assert_eq!(v["candidates"].as_array().unwrap().len(), 32); // 4 parts × 8 samples (default)
    assert_eq!(v["best"]["theta"].as_array().unwrap().len(), 48);
    assert_eq!(v["best"]["joints"].as_array().unwrap().len(), 21);
    assert!(v["parts"].as_array().unwrap().iter().all(|p| p["status"] == "used"));
    assert_eq!(v["warnings"], serde_json::json!([])); // docs/ENGINE.md, "Plausibility warnings"
    let tp = &v["task_part"]; // docs/ENGINE.md, "Task part"
    assert_eq!(
        (&tp["status"], &tp["label"], &tp["part"]),
        (&"visible".into(), &"handle".into(), &1.into())
    );
    assert_eq!(tp["targets"], serde_json::json!(["handle"]));
    assert!(tp["points"].as_u64().unwrap() >= 64, "{tp}");
    let png = std::fs::read(out.join("grasp.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let obj = std::fs::read_to_string(out.join("hand.obj")).unwrap();
    assert_eq!(obj.lines().filter(|l| l.starts_with("v ")).count(), 778);
    assert_eq!(obj.lines().filter(|l| l.starts_with("f ")).count(), 1538);
    let ply = partdex::ply::read_ply(&out.join("object.ply")).unwrap();
    assert_eq!(ply.points.len(), 6000);
    // same seed, same answer
    let again = once_mug_use(&["--seed", "3"]);
    let w: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(v["best"], w["best"]);
    assert_eq!(v["candidates"], w["candidates"]);
}

#[test]
fn once_reports_the_refinement_its_flags_choose() {
    use serde_json::json;
    let report = |args: &[&str]| -> serde_json::Value {
        let o = once_mug_use(&[&["--samples", "2"], args].concat());
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let d = partdex::engine::RefineOptions::DEFAULT;
    let cases = [
        (
            vec![],
            json!({"iters": d.iters, "top": d.top, "score": "penetration-aware", "part_rule": "votes", "close": false}),
        ),
        (
            vec!["--no-refine"],
            json!({"iters": 0, "top": 0, "score": "consistency", "part_rule": "max-e", "close": false}),
        ),
        (
            vec!["--refine-iters", "3", "--refine-top", "1", "--score", "penetration-aware"],
            json!({"iters": 3, "top": 1, "score": "penetration-aware", "part_rule": "votes", "close": false}),
        ),
        (
            vec!["--part-rule", "max-e"],
            json!({"iters": d.iters, "top": d.top, "score": "penetration-aware", "part_rule": "max-e", "close": false}),
        ),
        (
            vec!["--refine-close"],
            json!({"iters": d.iters, "top": d.top, "score": "penetration-aware", "part_rule": "votes", "close": true}),
        ),
    ];
    for (args, refine) in cases {
        let v = report(&args);
        assert_eq!(v["refine"], refine, "{args:?}");
        assert!(v["timings_us"]["refine"].is_u64(), "{}", v["timings_us"]);
        let iters = refine["iters"].as_u64().unwrap();
        let mut all = v["candidates"].as_array().unwrap().clone();
        all.push(v["best"].clone());
        for c in &all {
            // a measure is metres, or null when not measured (the engine's −1)
            let measure = |k: &str| c[k].is_null() || c[k].as_f64().is_some_and(|m| m >= 0.0);
            assert!(measure("penetration_m") && measure("contact_m"), "{c}");
            assert!(c["refined"].as_u64().is_some_and(|n| n <= iters), "{c}");
            if iters == 0 && refine["score"] == "consistency" {
                assert_eq!((&c["refined"], &c["penetration_m"]), (&json!(0), &json!(null)), "{c}");
            }
        }
    }
    let over = (partdex::engine::request::MAX_REFINE_ITERS + 1).to_string();
    let o = once_mug_use(&["--refine-iters", &over]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("refine"));
    let o = once_mug_use(&["--no-refine", "--refine-top", "2"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--no-refine"));
}

#[test]
fn once_refuses_bad_input_with_a_message() {
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_partdex-infer"))
            .current_dir(root())
            .args(args)
            .env("PARTDEX_LOG", "error")
            .output()
            .unwrap()
    };
    let o = run(&["once", "weights/objects/mug.ply", "--task", "juggle"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown task `juggle`"));
    let o = run(&["once", "weights/objects/mug.ply", "--task", "use", "--lambda=-1"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("lambda"));
    let o = run(&["once", "no/such.ply", "--task", "use"]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("no/such.ply"));
    let o = run(&["once", "weights/objects/mug.ply", "--task", "use", "--weights", "synth:huge:1"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown config `huge`"));
}

#[test]
fn bench_prints_a_table_and_json() {
    // the fixture request as a PLY, so that its labels match the tiny fixture bank
    let f = partdex::tensor_file::TensorFile::open(&common::fixture("tiny-request.safetensors"))
        .unwrap();
    let pts = f.f32("input.points", None).unwrap();
    let mask = f.int("input.part_mask", None).unwrap();
    let mut ply = String::from("ply\nformat ascii 1.0\ncomment category mug\n");
    for (n, l) in ["body", "handle", "rim", "logo"].iter().enumerate() {
        ply += &format!("comment part {n} {l}\n");
    }
    ply += &format!("element vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty ushort part_mask\nend_header\n", mask.len());
    for (p, m) in pts.chunks_exact(3).zip(&mask) {
        ply += &format!("{} {} {} {m}\n", p[0], p[1], p[2]);
    }
    let obj = common::scratch_dir("bench").join("mug.ply");
    std::fs::write(&obj, ply).unwrap();
    let fx = root().join("tests/fixtures");
    let base_with = |json: bool, extra: &[&str]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_partdex-infer"));
        c.current_dir(root())
            .args([
                "bench",
                "--sweep",
                "1x1,3x2",
                "--reps",
                "2",
                "--warmup",
                "1",
                "--threads-list",
                "1,2",
                "--refine",
                "off,2:1",
                "--object",
            ])
            .arg(&obj)
            .arg("--weights")
            .arg(fx.join("tiny-f32.safetensors"))
            .arg("--bank")
            .arg(fx.join("tiny-bank.safetensors"))
            .arg("--hand")
            .arg(fx.join("hand-test.safetensors"))
            .env("PARTDEX_LOG", "error")
            .args(extra);
        if json {
            c.arg("--json");
        }
        c.output().unwrap()
    };
    let base = |json: bool| base_with(json, &[]);
    let o = base(false);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t = String::from_utf8_lossy(&o.stdout);
    assert!(
        t.contains("| threads | parts | samples |")
            && t.contains("p99 ms")
            && t.contains("refine p50 | refine % of p50 |")
            && t.contains("kernels"),
        "{t}"
    );
    // threads × sweep × refinement, the refinement settings of a configuration side by side
    assert_eq!(t.lines().filter(|l| l.starts_with("| 1 |") || l.starts_with("| 2 |")).count(), 8);
    assert!(
        t.contains("| 1 | 1 | 1 | 1 | ddpm 100 | off |")
            && t.contains("| 1 | 1 | 1 | 1 | ddpm 100 | 2:1 |"),
        "{t}"
    );
    let j = base(true);
    assert!(j.status.success());
    let v: serde_json::Value = serde_json::from_slice(&j.stdout).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 8);
    assert!(rows.iter().all(|r| r["reps"] == 2 && r["total_ms"]["p50"].as_f64().unwrap() > 0.0));
    assert!(rows.iter().all(|r| r["refine_ms"]["p50"].as_f64().is_some()));
    let refine = |r: &serde_json::Value| (r["refine"].clone(), r["refine_iters"].clone());
    assert_eq!(refine(&rows[0]), (serde_json::json!("off"), serde_json::json!(0)));
    assert_eq!(refine(&rows[1]), (serde_json::json!("2:1"), serde_json::json!(2)));
    assert_eq!(
        (&rows[1]["parts"], &rows[2]["parts"]),
        (&serde_json::json!(1), &serde_json::json!(3))
    );
    assert_eq!(v["machine"]["model"], "tiny-synth-s1");
    // sampler steps are rows too (docs/MODEL.md, "Samplers"), outside the refinement settings
    let j = base_with(true, &["--steps", "0,5", "--sampler", "ddim"]);
    assert!(j.status.success(), "{}", String::from_utf8_lossy(&j.stderr));
    let v: serde_json::Value = serde_json::from_slice(&j.stdout).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 16);
    let steps: Vec<_> =
        rows[..4].iter().map(|r| (r["steps"].clone(), r["refine"].clone())).collect();
    let s = |n: u64, r: &str| (serde_json::json!(n), serde_json::json!(r));
    assert_eq!(steps, [s(100, "off"), s(100, "2:1"), s(5, "off"), s(5, "2:1")]);
    assert!(rows.iter().all(|r| r["sampler"] == "ddim"));
    let bad = base_with(false, &["--steps", "101"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("sampler steps 101 exceed"));
}

#[test]
fn readme_main_job_grasps_the_mug_by_its_handle() {
    // README quick start, first command: the shipped model, a shipped mug, task `use`
    let out = common::scratch_dir("readme-main-job");
    let o = once_mug_use(&["--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["best"]["label"], "handle", "{}", v["candidates"]);
    assert!(v["best"]["e"].as_f64().unwrap() > 0.1, "{}", v["best"]["e"]);
    assert!(out.join("grasp.png").exists());
}
