//! Request-time plausibility warnings (`docs/ENGINE.md`, "Plausibility warnings") with the
//! shipped model, bank and hand on the shipped objects: none on the objects as shipped; unit
//! errors (×100, ×0.001) and a 0.3 m shift flagged, with what the model then does asserted as
//! observed; the bits agree with an independent recomputation on every run; the `once` JSON
//! lists them by name.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use partdex::engine::request::MAX_COORD;
use partdex::engine::{warning, Engine, InferError, Request, Response};
use partdex::files::load_engine;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn engine() -> Engine {
    load_engine(&common::daemon::default_files()).unwrap()
}

fn plys(dir: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "ply"))
        .collect();
    v.sort();
    v
}

/// A shipped object, its points mapped by `f`.
struct Object {
    name: String,
    category: String,
    labels: Vec<String>,
    points: Vec<[f32; 3]>,
    mask: Vec<u16>,
}

/// The 30 shipped sample objects (all 18 categories of the default model's world, docs/DATASET.md,
/// "The wider world"), sorted by file name, their points mapped by `f`. The observations below
/// are the default model's.
fn objects(f: impl Fn([f32; 3]) -> [f32; 3]) -> Vec<Object> {
    let objs: Vec<Object> = plys("weights/objects")
        .iter()
        .map(|p| {
            let pc = partdex::ply::read_ply(p).unwrap();
            Object {
                name: p.file_name().unwrap().to_string_lossy().into_owned(),
                category: pc.category.clone().unwrap(),
                labels: pc.part_labels.clone(),
                points: pc.points.iter().map(|&q| f(q)).collect(),
                mask: pc.part_mask.clone().unwrap(),
            }
        })
        .collect();
    assert_eq!(objs.len(), 30);
    objs
}

/// Object `i`'s request: task hold/use/liftup by `i`, seed 100 + i, 1 or 2 samples per part.
fn run(eng: &mut Engine, resp: &mut Response, i: usize, o: &Object) -> Result<(), InferError> {
    let labels: Vec<&str> = o.labels.iter().map(String::as_str).collect();
    let req = Request {
        seed: 100 + i as u64,
        samples_per_part: 1 + i % 2,
        lambda: 0.005,
        min_part_points: 64,
        category: &o.category,
        task: ["hold", "use", "liftup"][i % 3],
        part_labels: &labels,
        points: &o.points,
        part_mask: &o.mask,
        refine: partdex::engine::RefineOptions::OFF,
        sampler: partdex::engine::SamplerOptions::PAPER,
    };
    let r = eng.infer(&req, resp);
    match &r {
        Ok(()) => check_bits(resp, &o.points, &o.name),
        Err(_) => assert_eq!(resp.warnings, 0, "{}: warnings after an error", o.name),
    }
    r
}

/// The engine's bits equal an independent recomputation from the definitions (bounding box of
/// the request's points, best E, centroid of the best hand's vertices).
fn check_bits(resp: &Response, points: &[[f32; 3]], name: &str) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a] as f64);
            hi[a] = hi[a].max(p[a] as f64);
        }
    }
    let diag = (0..3).map(|a| (hi[a] - lo[a]).powi(2)).sum::<f64>().sqrt();
    let centre = (0..3).map(|a| ((lo[a] + hi[a]) / 2.0).powi(2)).sum::<f64>().sqrt();
    let n = resp.best_vertices.len() as f64;
    let hc: Vec<f64> =
        (0..3).map(|a| resp.best_vertices.iter().map(|v| v[a] as f64).sum::<f64>() / n).collect();
    let hand = (0..3).map(|a| (lo[a] - hc[a]).max(hc[a] - hi[a]).max(0.0).powi(2)).sum::<f64>();
    let best_e = resp.best_candidate().unwrap().e;
    let mut want = 0;
    if diag < warning::MIN_EXTENT as f64 {
        want |= warning::EXTENT_TOO_SMALL;
    }
    if diag > warning::MAX_EXTENT as f64 {
        want |= warning::EXTENT_TOO_LARGE;
    }
    if centre > warning::MAX_CENTRE_DISTANCE as f64 {
        want |= warning::OFF_CENTRE;
    }
    if best_e == 0.0 {
        want |= warning::NO_CONTACT;
        assert!(resp.candidates.iter().all(|c| c.e == 0.0), "{name}: best E 0 but not all");
    }
    if hand.sqrt() > warning::MAX_HAND_DISTANCE as f64 {
        want |= warning::GRASP_FAR;
    }
    assert_eq!(
        resp.warnings,
        want,
        "{name}: {:?}",
        warning::names(resp.warnings).collect::<Vec<_>>()
    );
}

fn names(bits: u32) -> Vec<&'static str> {
    warning::names(bits).collect()
}

#[test]
fn names_and_descriptions_follow_the_bits_and_state_the_thresholds() {
    assert_eq!(
        names(warning::ALL),
        [
            "extent_too_small",
            "extent_too_large",
            "off_centre",
            "no_contact",
            "grasp_far",
            "task_part_missing"
        ]
    );
    assert_eq!(warning::describe(warning::ALL).count(), 6);
    assert_eq!(names(0), Vec::<&str>::new());
    assert_eq!(names(!warning::ALL), Vec::<&str>::new(), "unknown bits are skipped");
    assert_eq!(names(warning::OFF_CENTRE | warning::GRASP_FAR), ["off_centre", "grasp_far"]);
    let text = |b| warning::describe(b).next().unwrap();
    assert!(text(warning::EXTENT_TOO_SMALL).contains("2 cm"));
    assert!(text(warning::EXTENT_TOO_LARGE).contains("1 m"));
    assert!(text(warning::OFF_CENTRE).contains(&format!("{} m", warning::MAX_CENTRE_DISTANCE)));
    assert!(text(warning::GRASP_FAR).contains(&format!("{} m", warning::MAX_HAND_DISTANCE)));
    assert!(text(warning::TASK_PART_MISSING).contains("min_part_points"));
    assert_eq!((warning::MIN_EXTENT, warning::MAX_EXTENT), (0.02, 1.0));
}

#[test]
fn objects_of_the_training_distribution_trip_no_object_check() {
    // the shipped objects and the committed test split (tools/make_dataset.py: the training
    // generator with new seeds and proportions k ∈ [0.78, 1.25]³)
    let all: Vec<PathBuf> =
        plys("weights/objects").into_iter().chain(plys("weights/eval")).collect();
    assert_eq!(all.len(), 30 + 26);
    let mut max_centre = 0f32;
    for p in &all {
        let pc = partdex::ply::read_ply(p).unwrap();
        let b = warning::Bounds::of(&pc.points).unwrap();
        assert_eq!(warning::object_bits(&b), 0, "{}", p.display());
        // the frame of tools/make_objects.py: the origin lies on or in every object's box
        assert_eq!(b.distance_to([0.0; 3]), 0.0, "{}", p.display());
        max_centre = max_centre.max(warning::norm(b.centre()));
    }
    // the largest bounding-box centre distance (a trigger sprayer) leaves the margin of the
    // documented threshold
    assert!(max_centre > 0.14 && max_centre < 0.15, "{max_centre}");
}

#[test]
fn shipped_objects_trip_no_check_and_their_misses_are_flagged() {
    let mut eng = engine();
    let mut resp = eng.response();
    let mut seen = Vec::new();
    for (i, o) in objects(|p| p).iter().enumerate() {
        run(&mut eng, &mut resp, i, o).unwrap();
        let e = resp.best_candidate().unwrap().e;
        seen.push((o.name.clone(), names(resp.warnings), e > 0.0));
    }
    // observed with the default model: every answer touches its object and trips no check,
    // except the misses listed here, each flagged. These requests have one or two samples per
    // part and no refinement, so a miss is one whose few candidates all touch nothing (pieces 7
    // to 9 were trained to place the hands of the parts a task does not call for off the
    // object, so there the task's part's one or two samples are the only chances)
    let misses = ["knife-v1.ply", "pen-v1.ply", "pen.ply", "trigger_sprayer-v2.ply"];
    let want: Vec<_> = seen
        .iter()
        .map(|(name, _, _)| {
            let miss = misses.contains(&name.as_str());
            (name.clone(), if miss { vec!["no_contact"] } else { vec![] }, !miss)
        })
        .collect();
    // the whole table at once, so a model change shows every object that moved
    assert_eq!(seen, want);
    assert_eq!(seen.len(), 30);
}

#[test]
fn shifted_by_30_cm_is_off_centre_and_the_hand_misses_it() {
    // the model places the hand where the training objects are, not where this one is
    let mut eng = engine();
    let mut resp = eng.response();
    for (i, o) in objects(|p| [p[0] + 0.3, p[1], p[2]]).iter().enumerate() {
        run(&mut eng, &mut resp, i, o).unwrap();
        assert_eq!(names(resp.warnings), ["off_centre", "no_contact", "grasp_far"], "{}", o.name);
        assert_eq!(resp.best_candidate().unwrap().e, 0.0);
    }
}

#[test]
fn millimetre_sized_objects_are_too_small() {
    let mut eng = engine();
    let mut resp = eng.response();
    let mut seen = Vec::new();
    for (i, o) in objects(|p| p.map(|c| c * 0.001)).iter().enumerate() {
        run(&mut eng, &mut resp, i, o).unwrap();
        let e = resp.best_candidate().unwrap().e;
        seen.push((o.name.as_str().to_owned(), names(resp.warnings), e));
    }
    // observed with the default model: the whole object lies within 0.3 mm of the origin; the
    // hand goes where the category's training objects are, so it engulfs the speck (E = 1, a
    // "perfect" score for nonsense: only the extent flag tells) or misses it (E = 0), and for
    // twelve objects its centroid ends up more than 0.1 m away (pieces 7 to 9 were trained to
    // hold the hands of the parts a task does not call for 0.1 m off the object)
    let engulfed = ["bottle.ply", "mug.ply", "pen-v2.ply", "pliers.ply", "scissors-v1.ply"];
    let far = [
        "bottle-v2.ply",
        "kettle.ply",
        "knife-v1.ply",
        "knife-v2.ply",
        "mug-v2.ply",
        "pan.ply",
        "pen-v1.ply",
        "scissors.ply",
        "spatula.ply",
        "teapot.ply",
        "toothbrush.ply",
        "trigger_sprayer-v2.ply",
    ];
    let want: Vec<_> = seen
        .iter()
        .map(|(name, _, _)| {
            let n = name.as_str();
            let (w, e) = if engulfed.contains(&n) {
                (vec!["extent_too_small"], 1.0)
            } else if far.contains(&n) {
                (vec!["extent_too_small", "no_contact", "grasp_far"], 0.0)
            } else {
                (vec!["extent_too_small", "no_contact"], 0.0)
            };
            (name.clone(), w, e)
        })
        .collect();
    // the whole table at once, so a model change shows every object that moved
    assert_eq!(seen, want);
    assert_eq!(seen.len(), 30);
}

#[test]
fn centimetres_read_as_metres_are_too_large_or_refused() {
    let mut eng = engine();
    let mut resp = eng.response();
    let mut answered = Vec::new();
    for (i, o) in objects(|p| p.map(|c| c * 100.0)).iter().enumerate() {
        let max = o.points.iter().flatten().fold(0f32, |m, c| m.max(c.abs()));
        match run(&mut eng, &mut resp, i, o) {
            // the existing validation bound (docs/INPUTS.md) answers first where it applies
            Err(InferError::CoordinateOutOfRange { .. }) => assert!(max > MAX_COORD, "{}", o.name),
            Err(e) => panic!("{}: {e}", o.name),
            Ok(()) => {
                assert!(max <= MAX_COORD, "{}", o.name);
                answered.push((o.name.clone(), names(resp.warnings)));
            }
        }
    }
    // only objects within ±10 cm of the origin pass validation ×100: the cup, the mugs (base
    // and v2), the scissors and the screwdriver; the other 23 are refused with
    // CoordinateOutOfRange. Observed: the hand stays near the origin, which the metres-sized box
    // still contains (so not "far"), and touches none of the sparse points there
    let missed = ["extent_too_large", "off_centre", "no_contact"];
    let want: Vec<(String, Vec<&str>)> = [
        ("cup.ply", &missed[..]),
        ("mug-v2.ply", &missed),
        ("mug.ply", &missed),
        ("scissors-v1.ply", &missed),
        ("scissors-v2.ply", &missed),
        ("scissors.ply", &missed),
        ("screwdriver.ply", &missed),
    ]
    .iter()
    .map(|(n, f)| (n.to_string(), f.to_vec()))
    .collect();
    // the whole table at once, so a model change shows every object that moved
    assert_eq!(answered, want);
}

#[test]
fn warnings_are_cleared_at_each_request() {
    let mut eng = engine();
    let mut resp = eng.response();
    let mut far = objects(|p| [p[0] + 0.3, p[1], p[2]]);
    let near = objects(|p| p);
    let mug = near.iter().position(|o| o.name == "mug.ply").unwrap();
    run(&mut eng, &mut resp, mug, &far[mug]).unwrap();
    assert_ne!(resp.warnings, 0);
    run(&mut eng, &mut resp, mug, &near[mug]).unwrap();
    assert_eq!(resp.warnings, 0);
    run(&mut eng, &mut resp, mug, &far[mug]).unwrap();
    // an invalid request after a flagged one: the error leaves no stale warnings
    let mut bad = far.swap_remove(mug);
    bad.mask.iter_mut().for_each(|m| *m = 1 << 15);
    assert!(run(&mut eng, &mut resp, mug, &bad).is_err());
    assert_eq!(resp.warnings, 0);
}

/// Write `o` as an ASCII PLY of the format of tools/make_objects.py.
fn write_ply(path: &Path, o: &Object) {
    let mut s = format!("ply\nformat ascii 1.0\ncomment category {}\n", o.category);
    for (n, l) in o.labels.iter().enumerate() {
        s += &format!("comment part {n} {l}\n");
    }
    s += &format!("element vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty ushort part_mask\nend_header\n", o.points.len());
    for (p, m) in o.points.iter().zip(&o.mask) {
        s += &format!("{} {} {} {m}\n", p[0], p[1], p[2]);
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn once_json_lists_the_warnings_by_name() {
    let dir = common::scratch_dir("plausibility-once");
    let mug = objects(|p| [p[0] + 0.3, p[1], p[2]]).into_iter().find(|o| o.name == "mug.ply");
    let shifted = dir.join("mug-shifted.ply");
    write_ply(&shifted, &mug.unwrap());
    let once = |ply: &Path| {
        let o = Command::new(env!("CARGO_BIN_EXE_partdex-infer"))
            .current_dir(root())
            .arg("once")
            .arg(ply)
            .args(["--task", "use", "--samples", "2"])
            .env("PARTDEX_LOG", "error")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let v = once(&shifted);
    assert_eq!(v["warnings"], serde_json::json!(["off_centre", "no_contact", "grasp_far"]));
    let text = v["warning_text"].as_array().unwrap();
    assert_eq!(text.len(), 3);
    assert!(text[0].as_str().unwrap().contains("origin"));
    let v = once(&root().join("weights/objects/mug.ply"));
    assert_eq!(v["warnings"], serde_json::json!([]));
    assert_eq!(v["warning_text"], serde_json::json!([]));
}
