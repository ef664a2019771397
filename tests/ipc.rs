//! The real `partdex-infer serve` binary as a child process, talked to from this process over
//! iceoryx2: bit-equal answers to the in-process engine for every sample object, concurrent
//! clients, a client killed mid-request, a daemon killed and restarted, every bad request
//! answered with its status, the refinement options carried to the engine (and bad ones
//! refused), and the heartbeat's served count.

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

use common::daemon::{default_files, objects, prefix, serial, spawn, tiny_files};
use partdex::engine::{PartRule, RefineOptions, Score};
use partdex::files::load_engine;
use partdex::ipc::types::{read_str, write_str, GraspRequest, Status, MAX_POINTS, SCHEMA_VERSION};
use partdex::ipc::{Client, ClientError};

const T: Duration = Duration::from_secs(60);

#[test]
fn every_sample_object_matches_the_in_process_engine_bit_for_bit() {
    let _serial = serial();
    let files = default_files();
    let p = prefix("objects");
    let _d = spawn(&p, &files);
    let client = Client::connect(&p, T).unwrap();
    let mut eng = load_engine(&files).unwrap();
    let mut resp = eng.response();
    let objs = objects();
    assert_eq!(objs.len(), 30);
    for (i, path) in objs.iter().enumerate() {
        let pc = partdex::ply::read_ply(path).unwrap();
        let cat = pc.category.clone().unwrap();
        let labels: Vec<&str> = pc.part_labels.iter().map(String::as_str).collect();
        let mask = pc.part_mask.clone().unwrap();
        let task = ["hold", "use", "liftup"][i % 3];
        let seed = 100 + i as u64;
        let reply = client
            .call(T, |r| {
                assert!(Client::fill_cloud(r, &cat, task, &labels, &pc.points, &mask));
                r.seed = seed;
                r.samples_per_part = 1 + (i % 2) as u32;
            })
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let req = partdex::engine::Request {
            seed,
            samples_per_part: 1 + i % 2,
            lambda: 0.005,
            min_part_points: 64,
            category: &cat,
            task,
            part_labels: &labels,
            points: &pc.points,
            part_mask: &mask,
            refine: RefineOptions::DEFAULT, // what refine = 0 means over IPC
            sampler: partdex::engine::SamplerOptions::PAPER, // what sampler = steps = 0 mean
        };
        eng.infer(&req, &mut resp).unwrap();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(reply.n_candidates as usize, resp.candidates.len(), "{}", path.display());
        for (a, b) in reply.candidates.iter().zip(&resp.candidates) {
            assert_eq!((a.part, a.sample, a.e.to_bits()), (b.part, b.sample, b.e.to_bits()));
            assert_eq!(bits(&a.grasp), bits(&b.grasp), "{}", path.display());
            assert_eq!(
                (a.refined, a.penetration.to_bits(), a.contact.to_bits()),
                (b.refined.into(), b.penetration.to_bits(), b.contact.to_bits())
            );
        }
        let best = resp.best_candidate().unwrap();
        assert_eq!((reply.best_part, reply.best_sample), (best.part as u32, best.sample as u32));
        assert_eq!(bits(reply.best_joints.as_flattened()), bits(resp.best_joints.as_flattened()));
        assert_eq!(
            bits(reply.best_vertices.as_flattened()),
            bits(resp.best_vertices.as_flattened())
        );
        assert_eq!(read_str(&reply.model_id).unwrap(), partdex::files::DEFAULT_MODEL_ID);
    }
}

fn tiny_request(r: &mut GraspRequest, req: &common::model::OwnedRequest, seed: u64) {
    assert!(Client::fill_cloud(r, "mug", "use", &req.labels, &req.points, &req.mask));
    r.seed = seed;
    r.samples_per_part = 1;
}

#[test]
fn concurrent_clients_lose_nothing_and_mix_nothing_up() {
    let _serial = serial();
    let files = tiny_files();
    let p = prefix("concurrent");
    let _d = spawn(&p, &files);
    Client::connect(&p, T).unwrap();
    let threads: Vec<_> = (0..4u64)
        .map(|c| {
            let p = p.clone();
            std::thread::spawn(move || {
                let req = common::model::OwnedRequest::from_fixture("tiny");
                let client = Client::connect(&p, T).unwrap();
                let mut seen = Vec::new();
                for i in 0..250u64 {
                    let seed = c * 1000 + i;
                    let reply = client.call(T, |r| tiny_request(r, &req, seed)).unwrap();
                    // the description variant is seed mod 2: a mixed-up reply would show
                    assert_eq!(reply.variant as u64, seed % 2);
                    assert_eq!(reply.n_candidates, 3);
                    seen.push((reply.request_id, reply.best_grasp[0].to_bits(), seed));
                }
                seen
            })
        })
        .collect();
    let all: Vec<Vec<(u64, u32, u64)>> = threads.into_iter().map(|t| t.join().unwrap()).collect();
    // every reply carried its own request id, in order, and spot checks equal the engine
    let mut eng = load_engine(&tiny_files()).unwrap();
    let mut resp = eng.response();
    let req = common::model::OwnedRequest::from_fixture("tiny");
    for seen in &all {
        assert_eq!(seen.len(), 250);
        assert!(seen.iter().enumerate().all(|(i, s)| s.0 == i as u64 + 1));
        for s in seen.iter().step_by(50) {
            let mut q = req.request();
            q.seed = s.2;
            q.samples_per_part = 1;
            q.lambda = partdex::engine::request::DEFAULT_LAMBDA; // what lambda = 0 means over IPC
            q.refine = RefineOptions::DEFAULT; // and refine = 0
            eng.infer(&q, &mut resp).unwrap();
            assert_eq!(resp.best_candidate().unwrap().grasp[0].to_bits(), s.1, "seed {}", s.2);
        }
    }
}

#[test]
fn child_client_helper() {
    // Runs only as the child of `killed_client_does_not_stop_the_daemon`: sends a request and
    // hangs until it is killed.
    let Ok(p) = std::env::var("PARTDEX_IPC_CHILD_PREFIX") else { return };
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let client = Client::connect(&p, T).unwrap();
    println!("child connected");
    let _ = client.call(T, |r| {
        tiny_request(r, &req, 5);
        r.samples_per_part = 8;
    });
    std::thread::sleep(Duration::from_secs(60));
}

#[test]
fn killed_client_does_not_stop_the_daemon() {
    let _serial = serial();
    let files = tiny_files();
    let p = prefix("killclient");
    let _d = spawn(&p, &files);
    let client = Client::connect(&p, T).unwrap();
    let req = common::model::OwnedRequest::from_fixture("tiny");
    for round in 0..3 {
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "child_client_helper", "--nocapture"])
            .env("PARTDEX_IPC_CHILD_PREFIX", &p)
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(300 + 200 * round));
        child.kill().unwrap(); // SIGKILL, possibly mid-request
        child.wait().unwrap();
        let reply = client.call(T, |r| tiny_request(r, &req, 9)).unwrap();
        assert_eq!(reply.n_candidates, 3);
    }
}

#[test]
fn killed_daemon_restarts_and_serves() {
    let _serial = serial();
    let files = tiny_files();
    let p = prefix("restart");
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let mut d = spawn(&p, &files);
    {
        let client = Client::connect(&p, T).unwrap();
        client.call(T, |r| tiny_request(r, &req, 1)).unwrap();
    }
    d.0.kill().unwrap(); // SIGKILL: no cleanup
    d.0.wait().unwrap();
    drop(d);
    let _d2 = spawn(&p, &files);
    let start = std::time::Instant::now();
    let reply = loop {
        match Client::connect(&p, T)
            .and_then(|c| c.call(Duration::from_secs(20), |r| tiny_request(r, &req, 2)))
        {
            Ok(r) => break r,
            Err(e) if start.elapsed() < T => {
                eprintln!("retrying after restart: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
            Err(e) => panic!("restarted daemon does not serve: {e}"),
        }
    };
    assert_eq!(reply.n_candidates, 3);
}

#[test]
fn bad_requests_get_their_status_and_the_daemon_keeps_serving() {
    let _serial = serial();
    let files = tiny_files();
    let p = prefix("bad");
    let _d = spawn(&p, &files);
    let client = Client::connect(&p, T).unwrap();
    let req = common::model::OwnedRequest::from_fixture("tiny");
    type Edit = Box<dyn Fn(&mut GraspRequest)>;
    let cases: Vec<(&str, Edit, Status)> = vec![
        ("schema", Box::new(|r| r.schema_version = SCHEMA_VERSION + 1), Status::SchemaMismatch),
        ("unterminated", Box::new(|r| r.category = [b'm'; 32]), Status::BadField),
        (
            "not utf-8",
            Box::new(|r| r.task[..3].copy_from_slice(&[0xff, 0xfe, 0])),
            Status::BadField,
        ),
        (
            "label not utf-8",
            Box::new(|r| r.part_labels[2][..2].copy_from_slice(&[0xc3, 0x28])),
            Status::BadField,
        ),
        ("nan", Box::new(|r| r.points[3][0] = f32::NAN), Status::BadPoints),
        ("inf", Box::new(|r| r.points[4][2] = f32::NEG_INFINITY), Status::BadPoints),
        ("far", Box::new(|r| r.points[4][1] = 50.0), Status::BadPoints),
        ("zero points", Box::new(|r| r.n_points = 0), Status::BadPoints),
        ("too many points", Box::new(|r| r.n_points = MAX_POINTS as u32 + 1), Status::BadPoints),
        ("mask beyond parts", Box::new(|r| r.part_mask[0] = 1 << 9), Status::BadPoints),
        ("too many parts", Box::new(|r| r.n_parts = 17), Status::BadCounts),
        ("zero parts", Box::new(|r| r.n_parts = 0), Status::BadCounts),
        ("zero samples", Box::new(|r| r.samples_per_part = 0), Status::BadCounts),
        ("too many samples", Box::new(|r| r.samples_per_part = 9), Status::BadCounts),
        ("negative lambda", Box::new(|r| r.lambda = -1.0), Status::BadParameter),
        ("nan lambda", Box::new(|r| r.lambda = f32::NAN), Status::BadParameter),
        (
            "unknown category",
            Box::new(|r| {
                write_str(&mut r.category, "zeppelin");
            }),
            Status::UnknownLabel,
        ),
        (
            "unknown task",
            Box::new(|r| {
                write_str(&mut r.task, "juggle");
            }),
            Status::UnknownLabel,
        ),
        ("no usable part", Box::new(|r| r.min_part_points = 100_000), Status::UnknownLabel),
    ];
    for (name, edit, want) in &cases {
        let reply = client
            .call_raw(T, |r| {
                tiny_request(r, &req, 3);
                edit(r);
            })
            .unwrap();
        assert_eq!(
            Status::from_code(reply.status),
            *want,
            "{name}: {}",
            read_str(&reply.error).unwrap_or("?")
        );
        assert!(!read_str(&reply.error).unwrap().is_empty(), "{name}: empty error text");
        let ok = client.call(T, |r| tiny_request(r, &req, 3)).unwrap();
        assert_eq!(ok.n_candidates, 3, "{name}: daemon did not keep serving");
    }
    // a typed client error for a status
    match client.call(T, |r| {
        tiny_request(r, &req, 3);
        r.lambda = -1.0;
    }) {
        Err(ClientError::Status { status: Status::BadParameter, message }) => {
            assert!(message.contains("lambda"))
        }
        other => panic!("expected a status error, got {other:?}"),
    }
    // the heartbeat reports what was served
    let served = (2 * cases.len() + 1) as u64;
    let start = std::time::Instant::now();
    loop {
        let report = client.health(Duration::from_secs(5)).unwrap().expect("no heartbeat");
        assert!(report.alive && !report.stale(), "a live daemon's heartbeat: {report:?}");
        let h = report.health;
        assert_eq!(read_str(&h.model_id).unwrap(), "tiny-synth-s1");
        if h.served >= served {
            assert_eq!(h.served, served);
            assert_eq!(h.errors, cases.len() as u64 + 1);
            assert!(read_str(&h.last_error).unwrap().contains("lambda"));
            break;
        }
        assert!(start.elapsed() < T, "heartbeat never reached {served}: {}", h.served);
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn no_daemon_is_a_typed_error() {
    match Client::connect(&prefix("nobody"), Duration::from_millis(200)) {
        Err(ClientError::NoDaemon { .. }) => {}
        other => panic!("expected NoDaemon, got {other:?}"),
    }
}

#[test]
fn sigterm_and_sigint_shut_the_daemon_down_gracefully() {
    let _serial = serial();
    for signal in ["-TERM", "-INT"] {
        let p = prefix(&format!("signal{signal}"));
        let mut d = spawn(&p, &tiny_files());
        let req = common::model::OwnedRequest::from_fixture("tiny");
        {
            let client = Client::connect(&p, T).unwrap();
            client.call(T, |r| tiny_request(r, &req, 1)).unwrap();
        }
        let pid = d.0.id().to_string();
        assert!(Command::new("kill").args([signal, &pid]).status().unwrap().success());
        let start = std::time::Instant::now();
        let status = loop {
            if let Some(s) = d.0.try_wait().unwrap() {
                break s;
            }
            assert!(start.elapsed() < Duration::from_secs(10), "daemon ignored {signal}");
            std::thread::sleep(Duration::from_millis(20));
        };
        assert!(status.success(), "{signal}: exit status {status:?}");
        // its services are gone with it
        assert!(
            matches!(
                Client::connect(&p, Duration::from_millis(200)),
                Err(ClientError::NoDaemon { .. })
            ),
            "{signal}"
        );
    }
}

#[test]
fn plausibility_warnings_reach_the_controller() {
    use partdex::engine::request::warning;
    let _serial = serial();
    let files = default_files();
    let p = prefix("warnings");
    let _d = spawn(&p, &files);
    let client = Client::connect(&p, T).unwrap();
    let pc =
        partdex::ply::read_ply(&common::daemon::root().join("weights/objects/mug.ply")).unwrap();
    let labels: Vec<&str> = pc.part_labels.iter().map(String::as_str).collect();
    let mask = pc.part_mask.clone().unwrap();
    let ask = |shift: f32| {
        let pts: Vec<[f32; 3]> = pc.points.iter().map(|q| [q[0] + shift, q[1], q[2]]).collect();
        let reply = client
            .call(T, |r| {
                assert!(Client::fill_cloud(r, "mug", "use", &labels, &pts, &mask));
                r.seed = 3;
                r.samples_per_part = 2;
            })
            .unwrap();
        reply.warnings
    };
    // as shipped: no warning; 0.3 m off the origin: a grasp still comes (status OK), flagged
    assert_eq!(ask(0.0), 0);
    let w = ask(0.3);
    assert_ne!(w & warning::OFF_CENTRE, 0, "warnings {w:#x}");
    assert_ne!(w & warning::NO_CONTACT, 0, "warnings {w:#x}");
}

#[test]
fn the_task_part_s_presence_reaches_the_controller() {
    use partdex::engine::request::warning;
    use partdex::ipc::types::task_part;
    let _serial = serial();
    let files = default_files();
    let p = prefix("task-part");
    let _d = spawn(&p, &files);
    let client = Client::connect(&p, T).unwrap();
    let pc =
        partdex::ply::read_ply(&common::daemon::root().join("weights/objects/mug.ply")).unwrap();
    let labels: Vec<&str> = pc.part_labels.iter().map(String::as_str).collect();
    let handle = labels.iter().position(|&l| l == "handle").unwrap();
    let full = pc.part_mask.clone().unwrap();
    let n_handle = full.iter().filter(|&&m| m >> handle & 1 == 1).count() as u32;
    // the handle seen by `keep` points (the rest of it hidden), as a single view can give
    let ask = |keep: usize, labels: &[&str]| {
        let (pts, mask) = common::occlude(&pc.points, &full, handle, keep);
        client
            .call(T, |r| {
                assert!(Client::fill_cloud(r, "mug", "use", labels, &pts, &mask));
                r.seed = 3;
                r.samples_per_part = 1;
                r.set_sampler(partdex::engine::SamplerOptions {
                    steps: 10,
                    ..partdex::engine::SamplerOptions::PAPER
                });
            })
            .unwrap()
    };
    let seen = |r: &partdex::ipc::types::GraspResponse| {
        (
            r.status,
            r.task_part_status,
            r.task_part,
            r.task_part_points,
            r.warnings & warning::TASK_PART_MISSING,
        )
    };
    let r = ask(usize::MAX, &labels);
    assert_eq!(seen(&r), (0, task_part::VISIBLE, handle as u8, n_handle, 0));
    let r = ask(12, &labels);
    let missing = warning::TASK_PART_MISSING;
    assert_eq!(seen(&r), (0, task_part::TOO_FEW_POINTS, handle as u8, 12, missing));
    assert_ne!(r.best_part as usize, handle);
    let r = ask(0, &labels);
    assert_eq!(seen(&r), (0, task_part::TOO_FEW_POINTS, handle as u8, 0, missing));
    let mut renamed = labels.clone();
    renamed[handle] = "loop";
    let r = ask(usize::MAX, &renamed);
    assert_eq!(seen(&r), (0, task_part::NOT_LISTED, task_part::NONE, 0, missing));
    // nothing of a flagged answer stays with the next one
    let r = ask(usize::MAX, &labels);
    assert_eq!(seen(&r), (0, task_part::VISIBLE, handle as u8, n_handle, 0));
}

/// The daemon's answer to the tiny request (seed 4, 2 samples per part) with `set` applied,
/// checked against the in-process engine given `want`: the same candidates bit for bit (their
/// refinement counts and measures included), and `want` echoed as the options in force.
fn refined_answer(
    client: &Client,
    eng: &mut partdex::engine::Engine,
    set: impl Fn(&mut GraspRequest),
    want: RefineOptions,
) -> Vec<(u32, f32, f32)> {
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let reply = client
        .call(T, |r| {
            tiny_request(r, &req, 4);
            r.samples_per_part = 2;
            set(r);
        })
        .unwrap_or_else(|e| panic!("{want:?}: {e}"));
    assert_eq!(reply.refine_in_force(), Some(want));
    let mut q = req.request();
    (q.seed, q.samples_per_part, q.refine) = (4, 2, want);
    q.lambda = partdex::engine::request::DEFAULT_LAMBDA;
    let mut resp = eng.response();
    eng.infer(&q, &mut resp).unwrap();
    let got = &reply.candidates[..reply.n_candidates as usize];
    assert_eq!(got.len(), resp.candidates.len());
    let best = &resp.candidates[resp.best];
    assert_eq!((reply.best_part, reply.best_sample), (best.part.into(), best.sample.into()));
    if !want.active() {
        // unrefined: the answer is the rule's choice over the daemon's own raw E
        let e: Vec<f32> = got.iter().map(|c| c.e).collect();
        let pick = match want.part {
            PartRule::MaxE => partdex::select::select(&e),
            PartRule::Votes => partdex::select::select_part_votes(&e, 2),
        };
        let c = &got[pick.unwrap()];
        assert_eq!((reply.best_part, reply.best_sample), (c.part.into(), c.sample.into()));
    }
    for (a, b) in got.iter().zip(&resp.candidates) {
        let bits = |g: &[f32]| g.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!((a.part, a.sample, bits(&a.grasp)), (b.part, b.sample, bits(&b.grasp)));
        assert_eq!(
            (a.refined, a.e.to_bits(), a.penetration.to_bits(), a.contact.to_bits()),
            (b.refined.into(), b.e.to_bits(), b.penetration.to_bits(), b.contact.to_bits())
        );
    }
    got.iter().map(|c| (c.refined, c.penetration, c.contact)).collect()
}

#[test]
fn refinement_options_reach_the_engine_and_bad_ones_are_refused_by_name() {
    let _serial = serial();
    let files = tiny_files();
    let p = prefix("refine");
    let _d = spawn(&p, &files);
    let client = Client::connect(&p, T).unwrap();
    let mut eng = load_engine(&files).unwrap();
    // off: nothing refined, nothing measured
    let off = refined_answer(&client, &mut eng, |r| r.set_refine_off(), RefineOptions::OFF);
    assert_eq!(off.len(), 6);
    assert!(off.iter().all(|&c| c == (0, -1.0, -1.0)), "{off:?}");
    // default (the fill's zeros) and explicit options: what the engine does with them, and
    // never more iterations or refined candidates than asked for
    let explicit = RefineOptions {
        iters: 2,
        top: 1,
        score: Score::PenetrationAware,
        part: PartRule::MaxE,
        close: false,
    };
    // the part-vote rule without refinement
    let votes = RefineOptions { part: PartRule::Votes, ..RefineOptions::OFF };
    for (set, want) in [
        (
            Box::new(|_: &mut GraspRequest| {}) as Box<dyn Fn(&mut GraspRequest)>,
            RefineOptions::DEFAULT,
        ),
        (Box::new(move |r: &mut GraspRequest| r.set_refine(explicit)), explicit),
        (Box::new(move |r: &mut GraspRequest| r.set_refine(votes)), votes),
    ] {
        let got = refined_answer(&client, &mut eng, set, want);
        assert!(got.iter().all(|c| c.0 as usize <= want.iters), "{want:?}: {got:?}");
        assert!(got.iter().filter(|c| c.0 > 0).count() <= want.top, "{want:?}: {got:?}");
    }
    let req = common::model::OwnedRequest::from_fixture("tiny");
    const MAX: usize = partdex::engine::request::MAX_REFINE_ITERS;
    type Edit = fn(&mut GraspRequest);
    let bad: [(Edit, String); 6] = [
        (|r| r.refine = 7, "refine is not 0 (default), 1 (off) or 2".into()),
        (
            |r| (r.refine, r.refine_iters) = (2, MAX as u16 + 1),
            format!("refine_iters exceeds {MAX}"),
        ),
        (|r| (r.refine, r.score) = (2, 9), "score is not 0 (consistency) or 1".into()),
        (|r| r.refine_top = 3, "refine_top must be 0 unless refine is 2".into()),
        (|r| (r.refine, r.part_rule) = (2, 4), "part_rule is not 0 (max E) or 1".into()),
        (|r| r.part_rule = 1, "part_rule must be 0 unless refine is 2".into()),
    ];
    for (edit, text) in &bad {
        match client.call(T, |r| {
            tiny_request(r, &req, 4);
            edit(r);
        }) {
            Err(ClientError::Status { status: Status::BadParameter, message }) => {
                assert!(
                    message.starts_with(text.as_str()),
                    "{message:?} does not start with {text:?}"
                )
            }
            other => panic!("{text}: expected BadParameter, got {other:?}"),
        }
    }
}

/// Schema 4's sampler fields (docs/IPC.md, "Sampler options"): the daemon's answer with a
/// few-step sampler equals the in-process engine's bit for bit, the reply echoes the sampler
/// that ran (the model's T for a request's 0), and bad sampler fields are refused by name.
#[test]
fn sampler_options_reach_the_engine_and_bad_ones_are_refused_by_name() {
    use partdex::engine::{SamplerKind, SamplerOptions};
    use partdex::ipc::types::sampler;
    let _serial = serial();
    let files = tiny_files();
    let p = prefix("sampler");
    let _d = spawn(&p, &files);
    let client = Client::connect(&p, T).unwrap();
    let mut eng = load_engine(&files).unwrap();
    let req = common::model::OwnedRequest::from_fixture("tiny");
    let mut resp = eng.response();
    let cases = [
        (SamplerOptions::PAPER, sampler::DDPM, 100),
        (SamplerOptions { kind: SamplerKind::Ddim, steps: 10, eta: 0.0 }, sampler::DDIM, 10),
        (SamplerOptions { kind: SamplerKind::Ddim, steps: 4, eta: 0.75 }, sampler::DDIM, 4),
        (SamplerOptions { kind: SamplerKind::Ddpm, steps: 20, eta: 0.0 }, sampler::DDPM, 20),
    ];
    let mut grasps = Vec::new();
    for (o, code, steps) in cases {
        let reply = client
            .call(T, |r| {
                tiny_request(r, &req, 4);
                r.set_refine_off();
                r.set_sampler(o);
            })
            .unwrap_or_else(|e| panic!("{o:?}: {e}"));
        assert_eq!((reply.sampler, reply.steps), (code, steps), "{o:?}");
        let mut q = req.request();
        (q.seed, q.samples_per_part, q.refine, q.sampler) = (4, 1, RefineOptions::OFF, o);
        q.lambda = partdex::engine::request::DEFAULT_LAMBDA;
        eng.infer(&q, &mut resp).unwrap();
        let bits = |g: &[f32]| g.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let got = &reply.candidates[..reply.n_candidates as usize];
        assert_eq!(got.len(), resp.candidates.len(), "{o:?}");
        for (a, b) in got.iter().zip(&resp.candidates) {
            assert_eq!((a.part, a.sample, bits(&a.grasp)), (b.part, b.sample, bits(&b.grasp)));
        }
        grasps.push(bits(&reply.best_grasp));
    }
    // every setting gave another answer
    for i in 0..grasps.len() {
        for j in i + 1..grasps.len() {
            assert_ne!(grasps[i], grasps[j], "settings {i} and {j}");
        }
    }
    type Edit = fn(&mut GraspRequest);
    let bad: [(Edit, &str); 3] = [
        (|r| r.sampler = 5, "sampler is not 0 (ddpm) or 1 (ddim)"),
        (|r| r.steps = 101, "sampler steps 101 exceed the model's 100 diffusion steps"),
        (|r| (r.sampler, r.steps, r.eta) = (1, 10, -0.5), "sampler eta -0.5 is invalid"),
    ];
    for (edit, text) in bad {
        match client.call(T, |r| {
            tiny_request(r, &req, 4);
            edit(r);
        }) {
            Err(ClientError::Status { status: Status::BadParameter, message }) => {
                assert!(message.starts_with(text), "{message:?} does not start with {text:?}")
            }
            other => panic!("{text}: expected BadParameter, got {other:?}"),
        }
    }
}
