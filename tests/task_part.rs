//! Whether the task's part is in the request (docs/ENGINE.md, "Task part"), through the engine
//! with the shipped model, bank and hand: the mug as shipped (the handle is seen), the handle
//! seen by too few points or none (as when it faces away from the camera), the handle not
//! listed, and a bank without targets (nothing checked, nothing flagged). The check changes no
//! other output: the shipped bank with its `targets` removed gives the same candidates bit for
//! bit.

mod common;

use partdex::engine::{
    warning, Engine, RefineOptions, Request, Response, SamplerOptions, TaskPart,
};
use partdex::files::load_engine;

struct Mug {
    labels: Vec<String>,
    points: Vec<[f32; 3]>,
    mask: Vec<u16>,
}

fn mug() -> Mug {
    let path = common::daemon::root().join("weights/objects/mug-v1.ply");
    let pc = partdex::ply::read_ply(&path).unwrap();
    Mug { labels: pc.part_labels.clone(), points: pc.points.clone(), mask: pc.part_mask.unwrap() }
}

impl Mug {
    fn part(&self, label: &str) -> usize {
        self.labels.iter().position(|l| l == label).unwrap()
    }

    /// The mug with only the first `keep` points of part `n` left (the points of other parts
    /// that are not in `n` stay): a handle that faces away from the camera.
    fn occluded(&self, n: usize, keep: usize) -> Mug {
        let (points, mask) = common::occlude(&self.points, &self.mask, n, keep);
        Mug { labels: self.labels.clone(), points, mask }
    }

    fn ask(&self, eng: &mut Engine, resp: &mut Response, task: &str) {
        let labels: Vec<&str> = self.labels.iter().map(String::as_str).collect();
        let req = Request {
            seed: 5,
            samples_per_part: 2,
            lambda: 0.005,
            min_part_points: 64,
            category: "mug",
            task,
            part_labels: &labels,
            points: &self.points,
            part_mask: &self.mask,
            refine: RefineOptions::OFF,
            sampler: SamplerOptions { steps: 10, ..SamplerOptions::PAPER },
        };
        eng.infer(&req, resp).unwrap();
    }
}

fn engine() -> Engine {
    load_engine(&common::daemon::default_files()).unwrap()
}

#[test]
fn the_seen_task_part_is_reported_and_not_flagged() {
    let (mut eng, m) = (engine(), mug());
    let mut resp = eng.response();
    let handle = m.part("handle");
    let points = m.mask.iter().filter(|&&b| b >> handle & 1 == 1).count() as u32;
    m.ask(&mut eng, &mut resp, "use");
    assert_eq!(resp.task_part, TaskPart::Visible { part: handle as u16, points });
    assert_eq!(resp.warnings & warning::TASK_PART_MISSING, 0);
    m.ask(&mut eng, &mut resp, "hold");
    let body = m.part("body") as u16;
    assert!(matches!(resp.task_part, TaskPart::Visible { part, .. } if part == body));
}

#[test]
fn a_task_part_seen_by_too_few_points_or_none_is_flagged() {
    let (mut eng, m) = (engine(), mug());
    let mut resp = eng.response();
    let handle = m.part("handle");
    for keep in [63, 10, 0] {
        let seen = m.occluded(handle, keep);
        seen.ask(&mut eng, &mut resp, "use");
        assert_eq!(
            resp.task_part,
            TaskPart::TooFewPoints { part: handle as u16, points: keep as u32 },
            "{keep} handle points"
        );
        assert!(!resp.task_part.present());
        assert_ne!(resp.warnings & warning::TASK_PART_MISSING, 0, "{keep}: {:#x}", resp.warnings);
        // the handle was not encoded, so the grasp is on another part: what the flag says
        let best = resp.best_candidate().unwrap();
        assert_ne!(best.part as usize, handle);
        // hold's part (the body) is still seen: not flagged
        seen.ask(&mut eng, &mut resp, "hold");
        assert_eq!(resp.warnings & warning::TASK_PART_MISSING, 0, "{keep}");
    }
    // exactly min_part_points: seen
    m.occluded(handle, 64).ask(&mut eng, &mut resp, "use");
    assert_eq!(resp.task_part, TaskPart::Visible { part: handle as u16, points: 64 });
    assert_eq!(resp.warnings & warning::TASK_PART_MISSING, 0);
}

#[test]
fn a_task_part_that_is_not_listed_is_flagged() {
    let (mut eng, mut m) = (engine(), mug());
    let mut resp = eng.response();
    let handle = m.part("handle");
    m.labels[handle] = "loop".into(); // a label the bank does not know: skipped, not the target
    m.ask(&mut eng, &mut resp, "use");
    assert_eq!(resp.task_part, TaskPart::NotListed);
    assert_ne!(resp.warnings & warning::TASK_PART_MISSING, 0);
    let names: Vec<&str> = warning::names(resp.warnings).collect();
    assert!(names.contains(&"task_part_missing"), "{names:?}");
}

#[test]
fn the_check_changes_no_other_output() {
    let mut files = common::daemon::default_files();
    let mut bank = common::Parts::read(&files.bank);
    assert!(bank.meta.remove("targets").is_some());
    files.bank = common::scratch_dir("task-part-no-targets").join("bank.safetensors");
    bank.write(&files.bank);
    let (mut checked, mut unchecked, m) = (engine(), load_engine(&files).unwrap(), mug());
    let (mut a, mut b) = (checked.response(), unchecked.response());
    for seen in [m.occluded(m.part("handle"), 0), m] {
        seen.ask(&mut checked, &mut a, "use");
        seen.ask(&mut unchecked, &mut b, "use");
        assert_eq!(b.task_part, TaskPart::Unchecked);
        assert_eq!(a.candidates, b.candidates);
        assert_eq!(
            (a.best, a.best_joints, &a.best_vertices),
            (b.best, b.best_joints, &b.best_vertices)
        );
        assert_eq!(a.warnings & !warning::TASK_PART_MISSING, b.warnings);
        assert_eq!(b.warnings & warning::TASK_PART_MISSING, 0);
    }
}

#[test]
fn a_bank_without_targets_checks_nothing() {
    // the tiny fixture bank carries no `targets`
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let mut eng = common::model::engine("tiny", 1);
    let mut resp = eng.response();
    req.with(|q| eng.infer(q, &mut resp)).unwrap();
    assert_eq!(resp.task_part, TaskPart::Unchecked);
    assert!(resp.task_part.present());
    assert_eq!(resp.warnings & warning::TASK_PART_MISSING, 0);
}

#[test]
fn the_best_seen_target_wins_when_a_task_names_several() {
    let targets = vec!["handle".to_string(), "grip".to_string()];
    let labels = ["grip", "body", "handle"];
    let pts = [40, 900, 70];
    let of = |min| TaskPart::of(&targets, &labels, min, |n| pts[n]);
    assert_eq!(of(64), TaskPart::Visible { part: 2, points: 70 });
    assert_eq!(of(30), TaskPart::Visible { part: 2, points: 70 }, "more points first");
    assert_eq!(of(100), TaskPart::TooFewPoints { part: 2, points: 70 });
    assert_eq!(TaskPart::of(&targets, &["body"], 64, |_| 900), TaskPart::NotListed);
    assert_eq!(TaskPart::of(&[], &labels, 64, |n| pts[n]), TaskPart::Unchecked);
    let tie = TaskPart::of(&targets, &["handle", "grip"], 64, |_| 80);
    assert_eq!(tie, TaskPart::Visible { part: 0, points: 80 }, "ties to the lower index");
}
