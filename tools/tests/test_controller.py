"""The Python controller (examples/controller.py, iceoryx2's Python binding) against the real
daemon binary with the tiny fixture model: its answers are bit-equal to the Rust client's
(examples/controller.rs --json) for the same objects, seeds and refinement options, the options
reach the engine (the reply's options in force; nothing refined with refinement off), bad requests
get their status and error text, and a daemon that is not there (or dies) is reported quickly.

Needs target/release/partdex-infer and target/release/examples/controller (`cargo test --release
--workspace` builds both; .ci/run runs it first). Without them the tests are skipped, except
under CI, where they fail."""

import importlib.util
import json
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DAEMON = ROOT / "target" / "release" / "partdex-infer"
RUST_CONTROLLER = ROOT / "target" / "release" / "examples" / "controller"
FIXTURES = ROOT / "tests" / "fixtures"
OBJECTS = ["weights/objects/mug.ply", "weights/objects/mug-v1.ply"]  # ASCII, binary LE

_missing = [str(p.relative_to(ROOT)) for p in (DAEMON, RUST_CONTROLLER) if not p.exists()]
if _missing and not os.environ.get("CI"):
    pytest.skip(f"{', '.join(_missing)} not built: run `cargo test --release --workspace` first",
                allow_module_level=True)
assert not _missing, f"{_missing} not built (CI runs `cargo test --release --workspace` first)"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ctl = _load("controller")
ipc = ctl.ipc


def spawn(prefix):
    """`partdex-infer serve` with the tiny fixture model under `prefix` (as tests/common/daemon.rs)."""
    return subprocess.Popen(
        [str(DAEMON), "serve", "--prefix", prefix, "--threads", "2",
         "--weights", str(FIXTURES / "tiny-f32.safetensors"),
         "--bank", str(FIXTURES / "tiny-bank.safetensors"),
         "--hand", str(FIXTURES / "hand-test.safetensors")],
        cwd=ROOT, stdout=subprocess.DEVNULL, env={**{k: v for k, v in os.environ.items() if k not in ("PARTDEX_CONFIG", "PARTDEX_DATA")}, "PARTDEX_LOG": "warn"},
    )


def stop(proc):
    proc.kill()
    proc.wait(timeout=30)


@pytest.fixture(scope="module")
def daemon():
    prefix = f"partdex-pytest-{os.getpid()}"
    proc = spawn(prefix)
    try:
        yield prefix, ctl.Controller(prefix, timeout=60.0)
    finally:
        stop(proc)


def _bits(arr, n=None):
    raw = bytes(arr)
    count = len(raw) // 4 if n is None else n
    return list(struct.unpack(f"<{count}I", raw[:4 * count]))


def f32_bits(x):
    return struct.unpack("<I", struct.pack("<f", x))[0]


def as_json(seed, r):
    """A reply as examples/controller.rs --json prints it (floats as f32 bit patterns)."""
    n, parts = r.n_candidates, r.n_parts
    return {
        "seed": seed, "status": r.status, "error": ctl.read_str(r.error),
        "model_id": ctl.read_str(r.model_id), "best_part": r.best_part,
        "best_sample": r.best_sample, "best_e": f32_bits(r.best_e),
        "best_grasp": _bits(r.best_grasp), "best_joints": _bits(r.best_joints),
        "best_vertices": _bits(r.best_vertices), "variant": r.variant, "warnings": r.warnings,
        "refine": [r.refine_iters, r.refine_top, r.score, r.part_rule],
        "sampler": [r.sampler, r.steps],
        "task_part": [r.task_part_status, r.task_part, r.task_part_points],
        "candidates": [[c.part, c.sample, f32_bits(c.e), _bits(c.grasp), c.refined,
                        f32_bits(c.penetration), f32_bits(c.contact)]
                       for c in r.candidates[:n]],
        "part_status": list(r.part_status[:parts]), "part_points": list(r.part_points[:parts]),
    }


# (the Rust controller's flags, the Python controller's `refine` and `sampler`) for the same
# request
REFINES = [
    ([], None, None),
    (["--no-refine"], ctl.OFF, None),
    (["--refine-iters", "2", "--refine-top", "1", "--score", "penetration-aware"],
     ctl.Refine(2, 1, ipc.SCORE_PENETRATION_AWARE, ipc.PART_RULE_VOTES), None),
    (["--part-rule", "max-e"], ctl.DEFAULT_REFINE._replace(part_rule=ipc.PART_RULE_MAX_E), None),
    (["--steps", "10", "--sampler", "ddim"], None, ctl.Sampler(10, ipc.SAMPLER_DDIM, 0.0)),
    (["--no-refine", "--steps", "5", "--sampler", "ddim", "--eta", "0.5"], ctl.OFF,
     ctl.Sampler(5, ipc.SAMPLER_DDIM, 0.5)),
]


@pytest.mark.parametrize("obj", OBJECTS)
@pytest.mark.parametrize("flags, refine, sampler", REFINES)
def test_answers_equal_the_rust_clients_bit_for_bit(daemon, obj, flags, refine, sampler):
    prefix, c = daemon
    seeds, samples = 3, 2
    rust = subprocess.run(
        [str(RUST_CONTROLLER), obj, "use", "--prefix", prefix, "--seed", "0",
         "--seeds", str(seeds), "--samples", str(samples), "--json", *flags],
        cwd=ROOT, capture_output=True, text=True, timeout=120, check=True,
    )
    expected = [json.loads(line) for line in rust.stdout.splitlines()]
    assert len(expected) == seeds
    category, labels, points, mask = ctl.read_ply(ROOT / obj)
    assert (category, labels) == ("mug", ["body", "handle", "rim", "base"])
    for want in expected:
        got = as_json(want["seed"], c.call(category, "use", labels, points, mask,
                                           seed=want["seed"], samples=samples, refine=refine,
                                           sampler=sampler))
        assert got["status"] == ipc.Status.Ok and got["model_id"] == "tiny-synth-s1"
        assert len(got["candidates"]) == 3 * samples  # body, handle, rim (base: no description)
        assert got == want, f"{obj} seed {want['seed']}"
        # the sampler that ran: the model's T (the tiny fixture model: 100) unless asked
        assert got["sampler"] == ([sampler.kind, sampler.steps] if sampler else [0, 100])
    assert c.discarded == 0


def test_the_refinement_options_reach_the_engine(daemon):
    _, c = daemon
    category, labels, points, mask = ctl.read_ply(ROOT / OBJECTS[0])
    ask = lambda refine: c.call(category, "use", labels, points, mask, seed=5, samples=2,
                                refine=refine)
    off = ask(ctl.OFF)
    assert ctl.refine_in_force(off) == ctl.Refine(0, 0, ipc.SCORE_CONSISTENCY)
    cands = off.candidates[:off.n_candidates]
    assert [(x.refined, x.penetration, x.contact) for x in cands] == [(0, -1.0, -1.0)] * 6
    explicit = ctl.Refine(3, 2, ipc.SCORE_PENETRATION_AWARE)
    votes = ctl.Refine(0, 0, ipc.SCORE_CONSISTENCY, ipc.PART_RULE_VOTES)
    assert ctl.DEFAULT_REFINE.part_rule == ipc.PART_RULE_VOTES
    for refine, want in [(None, ctl.DEFAULT_REFINE), (explicit, explicit), (votes, votes)]:
        r = ask(refine)
        assert ctl.refine_in_force(r) == want  # what the engine ran with
        cands = r.candidates[:r.n_candidates]
        assert all(x.refined <= want.iters for x in cands)
        assert sum(x.refined > 0 for x in cands) <= want.top
        assert all(x.penetration >= 0 or x.penetration == -1.0 for x in cands)
    assert (ipc.DEFAULT_REFINE_ITERS, ipc.DEFAULT_REFINE_TOP) != (0, 0)  # default is not off
    with pytest.raises(ValueError):
        ctl.set_refine(ipc.GraspRequest(), ctl.Refine(1 << 16, 0))


def _reply(c, edit):
    category, labels, points, mask = ctl.read_ply(ROOT / OBJECTS[0])

    def fill(req):
        ctl.fill_cloud(req, category, "use", labels, points, mask)
        req.samples_per_part = 1
        edit(req)

    return c.call_raw(fill)


@pytest.mark.parametrize("edit, status, text", [
    (lambda r: ctl._put_str(r.category, "zeppelin"), ipc.Status.UnknownLabel,
     "unknown category `zeppelin`"),
    (lambda r: setattr(r, "n_parts", ipc.MAX_PARTS + 1), ipc.Status.BadCounts,
     "n_parts exceeds 16"),
    (lambda r: setattr(r, "schema_version", 1), ipc.Status.SchemaMismatch,
     "schema_version differs"),
    (lambda r: setattr(r, "refine", 3), ipc.Status.BadParameter,
     "refine is not 0 (default), 1 (off) or 2"),
    (lambda r: ctl.set_refine(r, ctl.Refine(ipc.MAX_REFINE_ITERS + 1, 0)),
     ipc.Status.BadParameter, f"refine_iters exceeds {ipc.MAX_REFINE_ITERS}"),
    (lambda r: ctl.set_refine(r, ctl.Refine(1, 1, 7)), ipc.Status.BadParameter,
     "score is not 0 (consistency) or 1"),
    (lambda r: setattr(r, "refine_iters", 4), ipc.Status.BadParameter,
     "refine_iters must be 0 unless refine is 2"),
    (lambda r: ctl.set_refine(r, ctl.Refine(1, 1, 0, 3)), ipc.Status.BadParameter,
     "part_rule is not 0 (max E) or 1 (votes)"),
    (lambda r: setattr(r, "sampler", 2), ipc.Status.BadParameter, "sampler is not 0 (ddpm) or 1"),
    (lambda r: ctl.set_sampler(r, ctl.Sampler(101)), ipc.Status.BadParameter,
     "sampler steps 101 exceed the model's 100 diffusion steps"),
    (lambda r: ctl.set_sampler(r, ctl.Sampler(10, ipc.SAMPLER_DDIM, 1.5)), ipc.Status.BadParameter,
     "sampler eta 1.5 is invalid"),
])
def test_a_bad_request_gets_its_status_and_error_text(daemon, edit, status, text):
    _, c = daemon
    r = _reply(c, edit)
    assert (ipc.Status(r.status), r.n_candidates) == (status, 0)
    assert text in ctl.read_str(r.error)
    with pytest.raises(ctl.StatusError) as e:
        c.call("zeppelin", "use", ["body"], [(0.0, 0.0, 0.0)], [1])
    assert e.value.status == ipc.Status.UnknownLabel


def test_no_daemon_is_a_clear_error_quickly():
    t0 = time.monotonic()
    with pytest.raises(ctl.NoDaemon, match="no partdex daemon under prefix"):
        ctl.Controller(f"partdex-pytest-nobody-{os.getpid()}", timeout=0.5)
    assert time.monotonic() - t0 < 5


def test_a_daemon_that_dies_is_reported_not_waited_for():
    prefix = f"partdex-pytest-{os.getpid()}-dies"
    proc = spawn(prefix)
    try:
        c = ctl.Controller(prefix, timeout=60.0)
        category, labels, points, mask = ctl.read_ply(ROOT / OBJECTS[0])
        assert c.call(category, "use", labels, points, mask, samples=1).status == ipc.Status.Ok
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        t0 = time.monotonic()
        with pytest.raises(ctl.DaemonGone):
            c.call(category, "use", labels, points, mask, samples=1, timeout=60.0)
        assert time.monotonic() - t0 < 5
    finally:
        if proc.poll() is None:
            stop(proc)


def test_an_admin_reload_from_python_answers_with_the_served_model(daemon):
    prefix, c = daemon
    # the daemon reloads the same files: it answers OK with the same model, and serves on
    assert ctl.reload(prefix, timeout=60.0) == "tiny-synth-s1"
    assert c.call_raw(lambda r: None).status != ipc.Status.Ok  # an empty request: refused
    with pytest.raises(ctl.NoDaemon):
        ctl.reload(f"partdex-pytest-nobody-{os.getpid()}", timeout=1.0)


def test_the_minimal_controllers_answer_the_same_grasp(daemon):
    """examples/minimal_controller.rs and .py against the daemon: the same grasp, printed."""
    prefix, _ = daemon
    rust = ROOT / "target" / "release" / "examples" / "minimal_controller"
    if not rust.exists() and not os.environ.get("CI"):
        pytest.skip("target/release/examples/minimal_controller not built")
    args = ["weights/objects/mug.ply", "use", prefix]
    outs = []
    for cmd in ([str(rust)], [sys.executable, str(ROOT / "examples" / "minimal_controller.py")]):
        out = subprocess.run(cmd + args, cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        outs.append(out.stdout.splitlines()[0])
    # "grasp on `part` (E = …)": the same part and consistency from both
    assert outs[0].split(", wrist")[0] == outs[1].split(", wrist")[0], outs
    assert outs[0].startswith("grasp on `"), outs
