//! `partdex-lab eval` (the evaluation lab, feature `lab`) on the shipped eval splits: its table
//! and JSON, per-category rows, seeds, partial views, and the refusals of a bad seed range or a
//! foreign set.

mod common;

use std::process::Command;

fn root() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn eval_cmd(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_partdex-lab"))
        .current_dir(root())
        .arg("eval")
        .args(args)
        .env("PARTDEX_LOG", "error")
        .output()
        .unwrap()
}

#[test]
fn eval_prints_the_table_writes_json_and_rates_the_ground_truth() {
    let dir = common::scratch_dir("eval");
    let json = dir.join("eval.json");
    let args = [
        "--only",
        "test-mug-00",
        "--seeds",
        "2",
        "--samples",
        "1",
        "--json",
        json.to_str().unwrap(),
    ];
    let o = eval_cmd(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    for s in [
        "| split | selection |",
        "| displace mean (cm) | displace var (cm²) |",
        "| held-out object | consistency |",
        "| held-out object | random part |",
        "| all | ground truth |",
    ] {
        assert!(table.contains(s), "missing `{s}` in\n{table}");
    }
    let rep: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(rep["objects"], 1);
    let free_fall = rep["displacement_free_fall_cm"].as_f64().unwrap();
    assert!((free_fall - 11.1).abs() < 0.1, "{free_fall}");
    let rows = rep["rows"].as_array().unwrap();
    let row = |split: &str, sel: &str| {
        rows.iter().find(|r| r["split"] == split && r["selection"] == sel).unwrap().clone()
    };
    // one mug: 3 tasks × 2 seeds answered by the engine
    assert_eq!(row("held-out object", "consistency")["requests"], 6);
    assert_eq!(row("held-out object", "random part")["requests"], 6);
    for r in rows {
        for k in ["part_accuracy", "part_accuracy_within", "on_part_contact", "contact_ratio"] {
            let v = r[k].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&v), "{k} = {v}");
        }
        assert!(r["penetration_depth_mm"].as_f64().unwrap() >= 0.0);
        assert!(r["penetration_volume_cm3"].as_f64().unwrap() >= 0.0);
        let d = r["displacement_mean_cm"].as_f64().unwrap();
        assert!((0.0..=free_fall * 1.001).contains(&d), "{r}");
        assert!(r["displacement_var_cm2"].as_f64().unwrap() >= 0.0, "{r}");
    }
    // the generator's grasps, measured exactly: on the task's part, touching, shallow
    let gt = row("all", "ground truth");
    assert_eq!(gt["part_accuracy"], 1.0);
    assert!(gt["requests"].as_u64().unwrap() >= 3);
    assert!(gt["contact_ratio"].as_f64().unwrap() >= 0.9, "{gt}");
    assert!(gt["on_part_contact"].as_f64().unwrap() >= 0.9, "{gt}");
    assert!(gt["penetration_depth_mm"].as_f64().unwrap() < 8.0, "{gt}");
    // … and they hold the mug: Grasp Displace far below the free fall
    assert!(gt["displacement_mean_cm"].as_f64().unwrap() < 1.0, "{gt}");
    // deterministic, except for the wall times (the columns headed "(ms)")
    let again = eval_cmd(&args);
    let (a, b) = (without_times(&table), without_times(&String::from_utf8_lossy(&again.stdout)));
    assert!(a.contains("| consistency |") && !a.contains("(ms)"), "{a}");
    assert_eq!(a, b);
}

/// The per-category rows split the split rows: for every split and selection their requests
/// and their correct selections add up to the split's, one row per category the split holds.
#[test]
fn eval_reports_each_category_and_they_add_up_to_the_split() {
    let dir = common::scratch_dir("eval-categories");
    let json = dir.join("eval.json");
    // the six-category world's set (6 objects; the default set has 18 with -00)
    let args =
        ["--set", "weights/eval", "--only=-00", "--seeds", "1", "--samples", "1", "--steps", "5"];
    let o = eval_cmd(&[&args[..], &["--json", json.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(table.contains("| split | category | selection |"), "{table}");
    let rep: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let cats = rep["categories"].as_array().unwrap();
    let names: std::collections::BTreeSet<&str> =
        cats.iter().map(|r| r["category"].as_str().unwrap()).collect();
    assert!(names.len() >= 3 && names.contains(&"bottle") && names.contains(&"mug"), "{names:?}");
    for r in rep["rows"].as_array().unwrap() {
        let (split, sel) = (r["split"].as_str().unwrap(), r["selection"].as_str().unwrap());
        if split == "all" || sel == "ground truth" {
            continue;
        }
        let mine: Vec<_> =
            cats.iter().filter(|c| c["split"] == split && c["selection"] == sel).collect();
        let n: u64 = mine.iter().map(|c| c["requests"].as_u64().unwrap()).sum();
        let correct: f64 = mine
            .iter()
            .map(|c| c["part_accuracy"].as_f64().unwrap() * c["requests"].as_f64().unwrap())
            .sum();
        assert_eq!(n, r["requests"].as_u64().unwrap(), "{split} {sel}");
        let want = r["part_accuracy"].as_f64().unwrap() * n as f64;
        assert!((correct - want).abs() < 1e-6, "{split} {sel}: {correct} vs {want}");
    }
    assert!(cats.iter().all(|c| c["selection"] != "ground truth"));
    assert!(rep["rows"].as_array().unwrap().iter().all(|r| r.get("category").is_none()));
    // held-out objects first, then the held-out category; names in order within each
    let order: Vec<(bool, &str)> = cats
        .iter()
        .map(|c| (c["split"] != "held-out object", c["category"].as_str().unwrap()))
        .collect();
    assert!(order.windows(2).all(|w| w[0] <= w[1]), "{order:?}");
    let mug = cats.iter().find(|c| c["category"] == "mug" && c["selection"] == "consistency");
    assert!(mug.unwrap()["request_ms"].as_f64().unwrap() > 0.0);
}

#[test]
fn eval_first_seed_runs_the_seeds_it_names() {
    let dir = common::scratch_dir("eval-first-seed");
    // one mug, seed 5 only; `extra` flags, the JSON report into `name`
    let run = |extra: &[&str], name: &str| {
        let json = dir.join(name);
        let args = ["--only", "test-mug-00", "--first-seed", "5", "--seeds", "1", "--samples", "1"];
        let o = eval_cmd(&[&args[..], extra, &["--json", json.to_str().unwrap()]].concat());
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let rep: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        (String::from_utf8_lossy(&o.stdout).to_string(), rep)
    };
    let (table, rep) = run(&[], "eval.json");
    assert!(table.contains("seeds 5..6, request seeds per object and task,"), "{table}");
    assert_eq!((rep["first_seed"].as_u64(), rep["seeds"].as_u64()), (Some(5), Some(1)));
    assert_eq!(rep["seeding"], "per object and task");
    // `--shared-seeds` (the seed itself in every request, as before 2026-12-17) answers other
    // requests: the same run's rows differ
    let (_, sh) = run(&["--shared-seeds"], "shared.json");
    assert_eq!(sh["seeding"], "shared");
    let consistency = |r: &serde_json::Value| {
        r["rows"].as_array().unwrap().iter().find(|r| r["selection"] == "consistency").cloned()
    };
    let (a, b) = (consistency(&rep).unwrap(), consistency(&sh).unwrap());
    assert_ne!(a["nearest_gt_cm"], b["nearest_gt_cm"], "{a}\n{b}");
    let rows = rep["rows"].as_array().unwrap();
    let answered = rows
        .iter()
        .find(|r| r["split"] == "held-out object" && r["selection"] == "consistency")
        .unwrap();
    assert_eq!(answered["requests"], 3, "one seed × 3 tasks");
}

#[test]
fn eval_on_partial_views_counts_the_hidden_task_parts_and_the_flags() {
    // test-mug-01-view0 shows the body but not the handle (docs/DATASET.md, "Partial views"):
    // hold is measured (on the complete mug), liftup and use are hidden and must be flagged
    let dir = common::scratch_dir("eval-partial");
    let json = dir.join("eval.json");
    let o = eval_cmd(&[
        "--set",
        "weights/eval-partial",
        "--only",
        "test-mug-01-view0",
        "--seeds",
        "2",
        "--samples",
        "1",
        "--steps",
        "5",
        "--language-ablation",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("liftup:hidden, flagged 2/2") && err.contains("use:hidden, flagged 2/2"),
        "{err}"
    );
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(table.contains("task part hidden"), "{table}");
    let rep: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let all = rep["task_part"].as_array().unwrap().iter().find(|v| v["split"] == "all").unwrap();
    assert_eq!(
        (&all["visible"], &all["visible_flagged"], &all["hidden"], &all["hidden_flagged"]),
        (&2.into(), &0.into(), &4.into(), &4.into())
    );
    let rows = rep["rows"].as_array().unwrap();
    let row = |sel: &str| {
        rows.iter().find(|r| r["split"] == "held-out object" && r["selection"] == sel).unwrap()
    };
    assert_eq!(row("consistency")["requests"], 2, "hold only, 2 seeds");
    assert_eq!(row("shuffled part texts")["requests"], 2);
    // measured on the complete mug: the simulation's collider is the complete object's (the
    // same box count as the complete split's test-mug-01), not the view's
    let whole = eval_cmd(&[
        "--set",
        "weights/eval",
        "--only",
        "test-mug-01",
        "--seeds",
        "1",
        "--samples",
        "1",
        "--steps",
        "5",
    ]);
    assert!(whole.status.success(), "{}", String::from_utf8_lossy(&whole.stderr));
    let boxes = |log: &str| {
        let at = log.find(" boxes, Grasp Displace").unwrap();
        log[..at].rsplit('(').next().unwrap().to_string()
    };
    let whole_err = String::from_utf8_lossy(&whole.stderr);
    assert_eq!(boxes(&err), boxes(&whole_err), "{err}\n{whole_err}");
    assert_eq!(row("ground truth")["part_accuracy"], 1.0);
}

#[test]
fn eval_refuses_a_seed_range_past_u64() {
    // before the check this wrapped in release builds and evaluated no seed at all
    let first = u64::MAX.to_string();
    let o = eval_cmd(&["--only", "test-mug-00", "--first-seed", &first, "--seeds", "2"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("overflows"), "{err}");
}

/// `table` (eval's Markdown) without its timing columns, the ones whose header names "(ms)":
/// wall times differ from run to run, everything else must not.
fn without_times(table: &str) -> String {
    let mut timed: Vec<usize> = Vec::new();
    let mut out = String::new();
    for line in table.lines() {
        if !line.starts_with('|') {
            timed.clear();
            out.push_str(line);
            out.push('\n');
            continue;
        }
        let cells: Vec<&str> = line.split('|').collect();
        if timed.is_empty() && line.contains("(ms)") {
            timed = (0..cells.len()).filter(|&i| cells[i].contains("(ms)")).collect();
        }
        let kept: Vec<&str> =
            cells.iter().enumerate().filter(|(i, _)| !timed.contains(i)).map(|(_, c)| *c).collect();
        out.push_str(&kept.join("|"));
        out.push('\n');
    }
    out
}

#[test]
fn eval_refuses_a_missing_or_foreign_set() {
    let o = eval_cmd(&["--set", "no/such/set"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no/such/set/ground-truth.safetensors"), "{err}");
    let dir = common::scratch_dir("eval-foreign");
    std::fs::copy(common::fixture("tiny-f32.safetensors"), dir.join("ground-truth.safetensors"))
        .unwrap();
    let o = eval_cmd(&["--set", dir.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("expected `partdex-eval/1`"), "{err}");
}
