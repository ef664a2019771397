"""Synthetic grasp generator and the training loop's shortcuts."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from partdex_ref.config import get_config
from partdex_ref.hand import rodrigues
from partdex_ref.model import PartDexTOG
from partdex_tools import make_dataset
from partdex_tools.make_objects import make_object_k
from partdex_tools.train import data, step

ROOT = Path(__file__).resolve().parents[2]
HAND = ROOT / "weights" / "hand-standin-right.safetensors"


def test_rotation_to_axis_angle_round_trips():
    rng = np.random.default_rng(0)
    q = np.linalg.qr(rng.normal(size=(64, 3, 3)))[0]
    q *= np.sign(np.linalg.det(q))[:, None, None]
    R = torch.from_numpy(q).float()
    back = rodrigues(make_dataset.rot_to_axis_angle(R).double()).float()
    assert (back - R).abs().max() < 1e-5
    # near π, where the naive log map breaks
    flip = torch.diag(torch.tensor([1.0, -1.0, -1.0]))[None]
    assert (rodrigues(make_dataset.rot_to_axis_angle(flip).double()).float() - flip).abs().max() < 1e-5


def test_accepted_grasps_hold_the_target_part():
    hand = make_dataset.Hand(HAND)
    pts, mask, labels = make_object_k("knife", (1.0, 1.0, 1.0), 12345, 3000)
    bit = labels.index("handle")
    g, st = make_dataset.synthesize_grasps(hand, pts, mask, bit, np.random.default_rng(3))
    assert len(g) >= 2 and st["accepted"] == len(g)
    assert all(p <= 1000 * make_dataset.MAX_PEN + 1e-6 for p in st["pen_mm"])
    assert all(s >= make_dataset.ON_TARGET for s in st["on_target"])
    # the hand really is at the handle: its vertices are within 5 mm of handle points
    verts, _ = hand.model.forward(torch.from_numpy(g))
    handle = torch.from_numpy(pts[((mask >> bit) & 1) == 1])
    for v in verts:
        assert torch.cdist(v.float(), handle).min() < 0.005


def test_grasps_do_not_depend_on_worker_count():
    spec = ("t-mug", "mug", np.array([1.0, 1.1, 0.9]), 777, 1)
    make_dataset._init_worker(HAND)
    a = make_dataset._one_object(spec)
    b = make_dataset._one_object(spec)
    for key in a[1]:
        assert np.array_equal(a[1][key], b[1][key])


def test_cached_index_encoder_and_grouped_attention_equal_the_reference(tmp_path):
    cfg = get_config("compact")
    pts, mask, labels = make_object_k("mug", (1.0, 1.0, 1.0), 5, 3000)
    xyz = pts[:1024]
    cloud = data.Cloud(torch.from_numpy(xyz), data.index_cloud(xyz, cfg, cfg["sa_radius"]))
    torch.manual_seed(0)
    model = PartDexTOG(cfg)
    step.self_check(model, cloud, cfg)  # raises if either shortcut differs


def test_single_group_checkpoint_resumes_into_the_two_group_optimizer():
    """A run saved before --text-lr (one Adam group) resumes with its moments matched per
    parameter, and the command line's learning rates win."""
    cfg = get_config("tiny")
    torch.manual_seed(0)
    model = PartDexTOG(cfg)
    old = torch.optim.Adam(model.parameters(), lr=1e-4)
    loss = sum(p.square().sum() for p in model.parameters())
    loss.backward()
    old.step()
    opt = step.make_optimizer(model, 3e-4, 1e-3)
    assert [g["lr"] for g in opt.param_groups] == [3e-4, 1e-3]
    text = {id(p) for p in step.text_params(model)}
    assert {id(p) for p in opt.param_groups[1]["params"]} == text
    step.load_optimizer(opt, model, old.state_dict(), 3e-4)
    for p in model.parameters():
        assert torch.equal(opt.state[p]["exp_avg"], old.state[p]["exp_avg"])
    assert [g["lr"] for g in opt.param_groups] == [3e-4, 1e-3]
    # and a two-group checkpoint round-trips, keeping the new rates
    state = opt.state_dict()
    opt2 = step.make_optimizer(model, 1e-4, 5e-4)
    step.load_optimizer(opt2, model, state, 1e-4)
    assert [g["lr"] for g in opt2.param_groups] == [1e-4, 5e-4]
    p0 = next(model.parameters())
    assert torch.equal(opt2.state[p0]["exp_avg_sq"], old.state[p0]["exp_avg_sq"])


def test_consistent_grasps_flags_what_the_selection_would_pick(tmp_path):
    """The training filter marks a ground-truth grasp iff the consistency measure (docs/MODEL.md, "Consistency and selection"; reference
    implementation, partdex_ref.select) picks the grasp's own part among the object's parts."""
    import json

    from partdex_ref.hand import HandModel
    from partdex_ref.io import read_hand
    from partdex_ref.select import consistency, min_distances, select

    hand = make_dataset.Hand(HAND)
    tasks = {"hold": "body", "use": "handle"}
    objects = {}  # two objects in two forked workers (one job per object)
    for name, seed in (("t-mug", 4242), ("t-mug2", 4243)):
        pts, mask, labels = make_object_k("mug", (1.0, 1.0, 1.0), seed, 3000)
        grasps = {}
        for task, part in tasks.items():
            g, _ = make_dataset.synthesize_grasps(hand, pts, mask, labels.index(part), np.random.default_rng(9))
            grasps[task] = g[:6]
        objects[name] = (pts, mask, labels, grasps)
    (tmp_path / "index.json").write_text(json.dumps([{"name": n, "labels": o[2], "tasks": tasks}
                                                     for n, o in objects.items()]))
    np.savez(tmp_path / "dataset.npz", **{k: v for n, (pts, mask, _, grasps) in objects.items()
                                          for k, v in {f"{n}/points": pts, f"{n}/mask": mask,
                                                       **{f"{n}/grasps/{t}": g for t, g in grasps.items()}}.items()})
    ok = data.consistent_grasps(tmp_path, HAND, lambda s: None, workers=2)
    assert (tmp_path / "consistent.pt").exists()
    # the optimiser found 2 + 1 grasps on the first mug, 6 + 0 on the second (its handle none)
    assert {n: {t: len(g) for t, g in o[3].items()} for n, o in objects.items()} == {
        "t-mug": {"hold": 2, "use": 1}, "t-mug2": {"hold": 6, "use": 0}}
    ref_hand = HandModel(read_hand(HAND)[1], dtype=torch.float32)
    for name, (pts, mask, labels, grasps) in objects.items():
        for task, part in tasks.items():
            flags = ok[f"{name}/grasps/{task}"]
            assert flags.dtype == torch.bool and len(flags) == len(grasps[task])
            for g, flag in zip(grasps[task], flags):
                verts, _ = ref_hand.forward(torch.from_numpy(g[None]).float())
                surf = ref_hand.surface_points(verts)[0]
                e = [consistency(min_distances(pts[((mask >> b) & 1) == 1], surf), 0.005)
                     for b in range(len(labels))]
                assert bool(flag) == (select(e) == labels.index(part))


def _tiny_dataset(tmp_path):
    """One training mug (two tasks, random grasps) as make_dataset writes it."""
    import json

    pts, mask, labels = make_object_k("mug", (1.0, 1.0, 1.0), 4243, 3000)
    rng = np.random.default_rng(1)
    tasks = {"hold": "body", "use": "handle"}
    g = {t: rng.standard_normal((5, 61)).astype(np.float32) for t in tasks}
    name = "train-mug-00"
    (tmp_path / "index.json").write_text(json.dumps([{"name": name, "category": "mug", "labels": labels,
                                                      "tasks": tasks, "split": "train", "k": [1.0, 1.0, 1.0],
                                                      "seed": 4243}]))
    np.savez(tmp_path / "dataset.npz", **{f"{name}/points": pts, f"{name}/mask": mask.astype(np.int32),
                                          **{f"{name}/grasps/{t}": v for t, v in g.items()}})


class _Texts:
    def draw(self, base, gen):
        gen.integers(3)
        return base


def test_partial_views_are_drawn_only_when_asked_and_show_the_task_part(tmp_path):
    cfg = dict(get_config("tiny"))
    _tiny_dataset(tmp_path)
    plain = data.prepare(tmp_path, "tiny", cfg, 1, lambda s: None)
    viewed = data.prepare(tmp_path, "tiny", cfg, 1, lambda s: None, views=4)
    assert plain[0].views is None and len(viewed[0].views) == 4
    again = data.prepare(tmp_path, "tiny", cfg, 1, lambda s: None, views=4)  # from the cache
    for a, b in zip(viewed[0].views, again[0].views):
        assert torch.equal(a.object_cloud.xyz, b.object_cloud.xyz) and a.part_clouds.keys() == b.part_clouds.keys()
    fresh = data.prepare_views(0, viewed[0].entry, cfg, 4)  # rendered again: the same bits
    assert all(torch.equal(a.object_cloud.xyz, b.object_cloud.xyz) for a, b in zip(fresh, viewed[0].views))
    refs = data.grasp_refs(viewed, True)
    # share 0: the very draws of a run without views (no extra random numbers)
    a = data.make_batch(plain, _Texts(), refs, np.random.default_rng(5), 32, 4)
    b = data.make_batch(viewed, _Texts(), refs, np.random.default_rng(5), 32, 4, 0.0)
    assert [(torch.equal(x.grasps, y.grasps), torch.equal(x.obj.xyz, y.obj.xyz)) for x, y in zip(a, b)] \
        == [(True, True)] * len(a)
    # share 1: every draw sees a view that shows its task's part, conditioned on a part it shows
    view_clouds = {id(v.object_cloud): v for v in viewed[0].views}
    rows = data.make_batch(viewed, _Texts(), refs, np.random.default_rng(6), 64, 4, 1.0)
    seen = 0
    for r in rows:
        v = view_clouds.get(id(r.obj))
        if v is None:  # only when no view shows the task's part
            task = "use" if r.cat_text.endswith("/use") else "hold"
            assert all(viewed[0].entry["tasks"][task] not in w.part_clouds for w in viewed[0].views)
            continue
        seen += 1
        task = r.cat_text.rsplit("/", 1)[1]
        assert viewed[0].entry["tasks"][task] in v.part_clouds
        assert any(r.part is c for c in v.part_clouds.values())
    assert seen > len(rows) // 2
    # a view shows no part the complete cloud lacks, and some view misses a part it has (the
    # mug's handle or base from some side: the views are partial)
    assert all(set(v.part_clouds) <= set(plain[0].part_clouds) for v in viewed[0].views)
    assert any(set(v.part_clouds) < set(plain[0].part_clouds) for v in viewed[0].views)


def test_a_run_keeps_its_schedule_and_the_export_writes_it(tmp_path):
    from partdex_ref.diffusion import Schedule
    from partdex_ref.io import read_model
    from partdex_tools.train import cli, run

    s = Schedule(**{"T": 100, "beta_start": 1e-4, "beta_end": 0.2, "kind": "linear"})
    assert s.alphas_cumprod_64[-1] < 1e-4 < 0.5 < Schedule().alphas_cumprod_64[-1]
    cfg = get_config("tiny")
    torch.manual_seed(0)
    model = PartDexTOG(cfg)
    args = cli.parse_args(["--config", "tiny", "--beta-end", "0.2"])
    state = run.new_state(model, args)
    state.schedule["beta_end"] = args.beta_end
    run.save(state, tmp_path / "ckpt.pt", "tiny", "test data")
    ck = torch.load(tmp_path / "ckpt.pt", weights_only=False)
    assert ck["schedule"]["beta_end"] == 0.2
    fresh = run.new_state(PartDexTOG(cfg), cli.parse_args(["--config", "tiny"]))
    run.resume(fresh, ck, args, lambda s: None)
    assert fresh.schedule == ck["schedule"]
    cli.export(tmp_path / "ckpt.pt", cli.parse_args(["--export", str(tmp_path / "m.safetensors")]))
    _, schedule, _, _ = read_model(tmp_path / "m.safetensors")
    assert schedule == {"T": 100, "beta_start": 1e-4, "beta_end": 0.2, "kind": "linear"}


def test_a_run_continues_from_its_exported_piece(tmp_path):
    """--init-from: a piece exported at the end of a sitting starts the next one with its weights
    (f16), step, time, phases, schedule and loss log; the next batches are not the first ones."""
    from partdex_ref.io import read_model
    from partdex_tools.train import cli, run

    cfg = get_config("tiny")
    torch.manual_seed(0)
    args = cli.parse_args(["--config", "tiny", "--beta-end", "0.2"])
    state = run.new_state(PartDexTOG(cfg), args)
    state.schedule["beta_end"] = 0.2
    state.step, state.trained_s, state.phases = 1234, 600.5, [[0, "phase one"], [1000, "phase two"]]
    run.save(state, tmp_path / "ckpt.pt", "tiny", "test data")
    (tmp_path / "loss.csv").write_text("step,seconds,train_loss,heldout_loss\n1230,600.0,0.5,\n")
    piece = tmp_path / "piece.safetensors"
    cli.export(tmp_path / "ckpt.pt", cli.parse_args(["--export", str(piece)]))
    assert cli.loss_log_of(piece).read_text().endswith("1230,600.0,0.5,\n")

    fresh = run.new_state(PartDexTOG(cfg), cli.parse_args(["--config", "tiny"]))
    run.init_from(fresh, piece, cfg, 0, lambda s: None)
    assert (fresh.step, fresh.trained_s, fresh.phases) == (1234, 600.5, state.phases)
    assert fresh.schedule == state.schedule
    _, _, _, tensors = read_model(piece)
    for m in (fresh.model, fresh.ema):
        sd = m.state_dict()
        for k, v in tensors.items():
            assert torch.equal(sd[k].float(), torch.from_numpy(v)), k
        # the f16 file is the EMA rounded, no more
        for k, v in state.ema.state_dict().items():
            if v.is_floating_point():
                assert torch.allclose(sd[k], v, rtol=1e-3, atol=1e-4), k
    assert fresh.gen.random() != np.random.default_rng(0).random()
    cli.start_loss_log(tmp_path / "next.csv", piece)
    assert (tmp_path / "next.csv").read_text() == cli.loss_log_of(piece).read_text()
    other = dict(cfg, d_model=cfg["d_model"] * 2)
    with pytest.raises(SystemExit, match="config"):
        run.init_from(fresh, piece, other, 0, lambda s: None)
    # a file without its run's history (the first shipped model) is refused: --warm-start takes it
    cli.export(tmp_path / "ckpt.pt", cli.parse_args(["--export", str(tmp_path / "plain.safetensors")]))
    from partdex_ref.io import read_model as rm, write_model

    c, sch, meta, t = rm(tmp_path / "plain.safetensors")
    write_model(tmp_path / "old.safetensors", c, t, dtype="f16", text_encoder=meta["text_encoder"],
                trained_on=meta["trained_on"], source_sha256=meta["source_sha256"], model_id="old",
                extra={"train_steps": "1234"})
    with pytest.raises(SystemExit, match="trained_s, phases.*--warm-start"):
        run.init_from(fresh, tmp_path / "old.safetensors", cfg, 0, lambda s: None)
    # the exported log stops at the exported step
    (tmp_path / "loss.csv").write_text("step,seconds,train_loss,heldout_loss\n1230,600.0,0.5,\n1240,601.0,0.4,\n")
    cli.copy_loss_log(tmp_path / "loss.csv", tmp_path / "cut.csv", 1234)
    assert (tmp_path / "cut.csv").read_text().splitlines()[-1] == "1230,600.0,0.5,"
    with pytest.raises(SystemExit):
        cli.parse_args(["--init-from", str(piece), "--warm-start", str(piece)])
    with pytest.raises(SystemExit):
        cli.parse_args(["--init-from", str(tmp_path / "missing.safetensors")])


def test_a_warm_start_takes_the_weights_but_keeps_its_normaliser_and_schedule(tmp_path):
    from partdex_tools.train import cli, run

    cfg = get_config("tiny")
    torch.manual_seed(0)
    donor = run.new_state(PartDexTOG(cfg), cli.parse_args(["--config", "tiny"]))
    donor.step, donor.phases = 500, [[0, "old data"]]
    run.save(donor, tmp_path / "ckpt.pt", "tiny", "old data")
    cli.export(tmp_path / "ckpt.pt", cli.parse_args(["--export", str(tmp_path / "old.safetensors")]))
    torch.manual_seed(1)
    fresh = run.new_state(PartDexTOG(cfg), cli.parse_args(["--config", "tiny"]))
    fresh.model.normalizer.offset.fill_(0.25)
    fresh.ema.normalizer.offset.fill_(0.25)
    run.warm_start(fresh, tmp_path / "old.safetensors", cfg, lambda s: None)
    assert fresh.step == 0 and "old.safetensors" in fresh.phases[0][1] and "β_end 0.01" in fresh.phases[0][1]
    for m in (fresh.model, fresh.ema):
        assert torch.all(m.normalizer.offset == 0.25)
        w, d = m.state_dict(), donor.ema.state_dict()
        moved = [k for k in d if d[k].is_floating_point() and not k.startswith("normalizer.")]
        assert moved and all(torch.allclose(w[k], d[k], rtol=1e-3, atol=1e-4) for k in moved)


def _same(a, b) -> bool:
    """Deep equality of the cache's plain form: tensors bit for bit (dtype and shape too)."""
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def test_preparation_in_parallel_gives_the_serial_bits(tmp_path):
    cfg = dict(get_config("tiny"))
    _tiny_dataset(tmp_path)
    entry = {"category": "mug", "k": [1.0, 1.1, 0.9], "seed": 77}
    jobs = [(0, entry, cfg, 2), (1, dict(entry, seed=78), cfg, 2)]
    serial = list(map(data._views_job, jobs))
    parallel = list(data._in_parallel(data._views_job, jobs, workers=2))
    assert len(parallel) == 2 and _same(serial, parallel)
    obj = json.loads((tmp_path / "index.json").read_text())[0]
    obj_jobs = [(tmp_path, 0, obj, cfg, 2), (tmp_path, 1, obj, cfg, 2)]
    serial = data._to_cache(list(map(data._object_job, obj_jobs)))
    parallel = data._to_cache(list(data._in_parallel(data._object_job, obj_jobs, workers=2)))
    assert _same(serial, parallel)
    assert not _same(serial[0]["clouds"], serial[1]["clouds"])  # the two draws differ


def test_grasp_file_rebuilds_the_dataset_and_checks_a_slice(tmp_path):
    """``--grasps-out`` keeps the optimiser's grasps bit for bit; ``--from-grasps`` rebuilds the
    same dataset and eval split from them without the optimiser; ``--check-grasps`` re-runs the
    optimiser on a slice and fails on a value moved beyond its tolerance or on a file made with
    other arguments."""
    from safetensors.numpy import load_file

    from partdex_ref.st import save as save_st

    small = ["--world", "six", "--train-per-cat", "1", "--test-per-cat", "0", "--held-out-objects", "1"]
    g = tmp_path / "grasps.safetensors"
    run = lambda name, *extra: make_dataset.main(  # noqa: E731
        small + ["--out", str(tmp_path / name), "--eval-out", str(tmp_path / f"eval-{name}"), *extra])
    assert run("made", "--grasps-out", str(g)) == 0
    assert run("rebuilt", "--from-grasps", str(g)) == 0
    made, rebuilt = (np.load(tmp_path / n / "dataset.npz") for n in ("made", "rebuilt"))
    assert sorted(made.files) == sorted(rebuilt.files) and any("/grasps/" in k for k in made.files)
    for key in made.files:
        assert made[key].dtype == rebuilt[key].dtype and made[key].tobytes() == rebuilt[key].tobytes(), key
    assert (tmp_path / "made/index.json").read_text() == (tmp_path / "rebuilt/index.json").read_text()
    for f in (tmp_path / "eval-made").iterdir():
        assert f.read_bytes() == (tmp_path / "eval-rebuilt" / f.name).read_bytes(), f.name
    check = small + ["--check-objects", "1", "--check-grasps"]
    assert make_dataset.main(check + [str(g)]) == 0
    # a value moved by 1e-5 in the slice's first array fails the check (the tolerance is 1e-6)
    arrays = load_file(str(g))
    first = sorted(k for k in arrays if k.startswith("train-mug-00/"))[0]
    arrays[first] = arrays[first].copy()
    arrays[first][0, 0] += 1e-5
    bad = tmp_path / "bad.safetensors"
    from safetensors import safe_open

    with safe_open(str(g), framework="np") as f:
        meta = f.metadata()
    save_st(arrays, str(bad), metadata=meta)
    assert make_dataset.main(check + [str(bad)]) == 1
    # a file made with another seed is refused, naming the field
    with pytest.raises(SystemExit, match="seed"):
        make_dataset.main(small + ["--seed", "8", "--out", str(tmp_path / "x"), "--eval-out", str(tmp_path / "eval-x"),
                           "--from-grasps", str(g)])


def test_an_eval_folder_of_another_split_is_refused_and_left_as_it_was(tmp_path, monkeypatch):
    """Writing a test split into a folder that holds another split's objects is refused before
    anything is written (2026-12-21: ``--world wide --from-grasps`` with the then default
    ``--eval-out weights/eval`` overwrote the six-category split's knife, mug and pen objects and
    added the wide world's beside them), and ``--world wide`` defaults to its own split."""
    small = ["--world", "six", "--train-per-cat", "1", "--test-per-cat", "0", "--held-out-objects", "1"]
    other = tmp_path / "eval"
    other.mkdir()
    (other / "novel-kettle-00.ply").write_bytes(b"another split's object")
    out = tmp_path / "data"
    with pytest.raises(SystemExit, match="novel-kettle-00.ply"):
        make_dataset.main(small + ["--out", str(out), "--eval-out", str(other)])
    assert not out.exists()
    assert sorted(p.name for p in other.iterdir()) == ["novel-kettle-00.ply"]
    assert (other / "novel-kettle-00.ply").read_bytes() == b"another split's object"
    # the committed splits pass the check for their own world's split (the generator's default
    # arguments) and are refused for the other's
    weights = make_dataset.ROOT / "weights"
    for world, own, crossed in (("six", "eval", "eval-wide"), ("wide", "eval-wide", "eval")):
        test = make_dataset.split_specs(world=world)[1]
        make_dataset.check_eval_folder(weights / own, test)
        with pytest.raises(SystemExit, match="another split"):
            make_dataset.check_eval_folder(weights / crossed, test)
    # each world's default folder is the one checked (and so the one written)
    seen = []
    monkeypatch.setattr(make_dataset, "check_eval_folder", lambda folder, test: seen.append(folder) or sys.exit(3))
    for world in ("six", "wide"):
        with pytest.raises(SystemExit):
            make_dataset.main(["--world", world, "--out", str(out)])
    assert [p.relative_to(make_dataset.ROOT).as_posix() for p in seen] == ["weights/eval", "weights/eval-wide"]
    assert not out.exists()


def test_task_or_off_pairing_conditions_and_moves_the_hand_off_the_object():
    """``--pairing task-or-off``: the conditioning part is the task's with the given share and
    another one otherwise; a non-task part's grasps are moved off the object (no object point
    within 5 cm of the moved hand, so E = 0 on every part) with θ and β unchanged; the uniform
    pairing draws the same random numbers as ever."""
    labels = ["body", "handle", "rim", "base"]
    gen = np.random.default_rng(0)
    assert {data._conditioning_part(labels, "handle", gen, 1.0) for _ in range(50)} == {"handle"}
    picks = [data._conditioning_part(labels, "handle", gen, 0.0) for _ in range(300)]
    assert "handle" not in picks and set(picks) == {"body", "rim", "base"}
    share = np.mean([data._conditioning_part(labels, "handle", gen, 0.5) == "handle" for _ in range(2000)])
    assert abs(share - 0.5) < 0.05
    assert data._conditioning_part(["handle"], "handle", gen, 0.0) == "handle"  # no other part
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    assert [data._conditioning_part(labels, "handle", a, None) for _ in range(20)] == \
        [labels[int(b.integers(len(labels)))] for _ in range(20)]

    hand = make_dataset.Hand(HAND)
    pts, mask, labels = make_object_k("mug", (1.0, 1.0, 1.0), 4242, 3000)
    g, _ = make_dataset.synthesize_grasps(hand, pts, mask, labels.index("handle"), np.random.default_rng(9))
    g = torch.from_numpy(g).float()
    obj = torch.from_numpy(pts).float()
    verts, _ = hand.model.forward(g)
    assert torch.cdist(verts, obj[None].expand(len(g), -1, -1)).amin(dim=(1, 2)).max() < 0.005  # on it
    centres = verts.mean(dim=1)
    moved = data.off_part(g, centres, obj.mean(dim=0))
    assert torch.equal(moved[:, :58], g[:, :58])
    step_len = (moved[:, 58:] - g[:, 58:]).norm(dim=1)
    assert torch.allclose(step_len, torch.full_like(step_len, data.OFF_DISTANCE), atol=1e-6)
    verts_off, _ = hand.model.forward(moved)
    assert torch.cdist(verts_off, obj[None].expand(len(g), -1, -1)).amin() > 0.05


def test_per_task_draws_weigh_every_category_task_alike(tmp_path):
    """``--draws per-task``: each (category, task) of the references gets the same total
    probability whatever its number of grasps, and every grasp of a pair alike; ``make_batch``
    draws with those probabilities, and without weights draws the same random numbers as ever."""
    from types import SimpleNamespace

    objs = [SimpleNamespace(category="sprayer"), SimpleNamespace(category="sprayer"), SimpleNamespace(category="mug")]
    refs = ([data.GraspRef(0, "hold", i) for i in range(30)] + [data.GraspRef(1, "hold", i) for i in range(10)]
            + [data.GraspRef(1, "use", 0), data.GraspRef(1, "use", 1)] + [data.GraspRef(2, "use", i) for i in range(7)])
    w = data.per_task_weights(objs, refs)
    assert w.shape == (len(refs),) and abs(w.sum() - 1.0) < 1e-12
    mass: dict = {}
    for r, p in zip(refs, w):
        mass.setdefault((objs[r.obj].category, r.task), []).append(p)
    assert sorted(mass) == [("mug", "use"), ("sprayer", "hold"), ("sprayer", "use")]
    for ps in mass.values():
        assert abs(sum(ps) - 1 / 3) < 1e-12 and max(ps) - min(ps) < 1e-15

    cfg = dict(get_config("tiny"))
    _tiny_dataset(tmp_path)
    objects = data.prepare(tmp_path, "tiny", cfg, 1, lambda s: None)
    objects[0].grasps["use"] = objects[0].grasps["use"][:1]  # 5 hold grasps, 1 use grasp
    refs = data.grasp_refs(objects, True)
    assert [r.task for r in refs].count("use") == 1 and len(refs) == 6
    # no weights: the (object, task) of each draw is the first integers of the stream, as ever
    a = data.make_batch(objects, _Texts(), refs, np.random.default_rng(5), 32, 4)
    old = np.random.default_rng(5).integers(len(refs), size=8)
    assert [r.cat_text for r in a] == [f"cat/mug/{refs[p].task}" for p in old]
    only_use = np.array([r.task == "use" for r in refs], dtype=np.float64)
    rows = data.make_batch(objects, _Texts(), refs, np.random.default_rng(5), 64, 4, weights=only_use / only_use.sum())
    assert {r.cat_text.rsplit("/", 1)[1] for r in rows} == {"use"}

    def use_share(weights):
        rows = data.make_batch(objects, _Texts(), refs, np.random.default_rng(3), 3000, 1, weights=weights)
        return np.mean([r.cat_text.endswith("/use") for r in rows])

    assert abs(use_share(None) - 1 / 6) < 0.03  # per grasp
    assert abs(use_share(data.per_task_weights(objects, refs)) - 0.5) < 0.03  # per (category, task)
