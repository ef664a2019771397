"""The grasp-success simulation (tools/partdex_tools/simulate.py, docs/SIMULATION.md) on scenes with
known answers, the object solids it collides, and `partdex-lab eval --sim mano` end to end.

The end-to-end test needs target/release/partdex-lab (`cargo test --release --workspace
--all-features` builds it; .ci/run runs that first): skipped without it, except under CI."""

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from partdex_tools import simulate as S
from partdex_tools.make_objects import _loft_faces, make_solid_k, write_obj

ROOT = Path(__file__).resolve().parents[2]
LAB = ROOT / "target" / "release" / "partdex-lab"


def pincer(gap=0.0, squeeze=S.SETTINGS["squeeze_rad"]):
    """A fixed palm plate above a 4 cm box and two hinged fingers on opposite faces of it (``gap``
    m away from them); positive hinge angles swing the fingers' lower ends toward the box."""
    palm = S.Body(-1, [0, 0, 0.06], np.eye(3), S.box_vertices([-0.04, -0.02, 0.05], [0.04, 0.02, 0.06]))
    bodies = [palm]
    for side in (1, -1):
        x = side * (0.0205 + gap)
        lo, hi = [min(x, x + side * 0.006), -0.015, -0.01], [max(x, x + side * 0.006), 0.015, 0.05]
        bodies.append(S.Body(0, [x, 0, 0.05], np.eye(3), S.box_vertices(lo, hi), hinges=[[0, side, 0]],
                             targets=[squeeze]))
    return bodies, [S.box_vertices([-0.02, -0.02, 0.0], [0.02, 0.02, 0.04])]


def test_a_box_between_two_opposed_fingers_holds_in_every_direction():
    v = S.verdict(S.simulate(*pincer()), penetration_mm=0.0)
    assert v["success"] and v["held"], v
    assert v["worst_move_cm"] < 1.0


def test_an_open_hand_drops_the_box():
    per_dir = S.simulate(*pincer(gap=0.03))
    assert per_dir["start_depth_m"] == 0.0
    v = S.verdict(per_dir, penetration_mm=0.0)
    assert not v["success"] and "-z" in v["failed_directions"]
    # it fell freely for the whole second: ½ g t²
    assert per_dir["-z"][0] == pytest.approx(0.5 * 9.81 * S.SETTINGS["gravity_s"] ** 2, rel=0.02)


def test_fingers_that_do_not_squeeze_let_the_box_slip():
    # touching both faces without pressing: nothing holds the box against gravity
    v = S.verdict(S.simulate(*pincer(gap=0.0005, squeeze=0.0)), penetration_mm=0.0)
    assert not v["held"]


def test_a_deep_hand_is_reported_not_counted():
    v = S.verdict(S.simulate(*pincer()), penetration_mm=9.0)
    assert v["held"] and not v["shallow"] and not v["success"]
    assert v["penetration_mm"] == 9.0


def test_the_same_scene_twice_gives_the_same_numbers():
    a, b = S.simulate(*pincer()), S.simulate(*pincer())
    assert set(a) == set(S.DIRECTIONS) | {"start_depth_m"}
    assert a == b


def test_the_closing_axes_curl_the_stand_in_fingers_toward_the_palm():
    from partdex_ref.io import read_hand

    _, arrays = read_hand(ROOT / "weights" / "hand-standin-right.safetensors")
    parents = [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14]
    v = arrays["v_template"].astype(float)
    rest = np.concatenate([arrays["J_regressor"].astype(float) @ v, v[arrays["tip_vertex_ids"]]])
    axes = S.closing_axes(parents, rest)
    tips = {3: 16 + 1, 6: 16 + 2, 9: 16 + 4, 12: 16 + 3, 15: 16}
    for j in range(1, 16):
        end = rest[tips[j - (j - 1) % 3 + 2]]  # the finger's tip
        moved = np.cross(axes[j], end - rest[j])  # velocity of the tip for a unit closing rate
        assert moved[1] < 0, f"joint {j} moves its tip to the back of the hand"
    for j in range(1, 13):  # the four fingers flex about MANO's +z (docs/MODEL.md, "Hand model")
        assert axes[j][2] > 0.95


def _edges_closed(faces):
    count = {}
    for a, b, c in faces:
        for e in ((a, b), (b, c), (c, a)):
            count[e] = count.get(e, 0) + 1
    # every directed edge once and its reverse once: closed and consistently wound
    return all(count.get((b, a), 0) == 1 for (a, b), n in count.items() if n == 1) and max(count.values()) == 1


def test_every_solid_piece_is_a_closed_outward_mesh(tmp_path):
    for cat in ("mug", "pen", "scissors", "kettle", "trigger_sprayer"):
        path = tmp_path / f"{cat}.obj"
        write_obj(path, make_solid_k(cat, (1.0, 1.0, 1.0)))
        verts, faces, pieces = [], [], []
        for line in path.read_text().splitlines():
            if line.startswith("o "):
                pieces.append([])
            elif line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:]])
            elif line.startswith("f "):
                pieces[-1].append(tuple(int(x) - 1 for x in line.split()[1:]))
        verts = np.array(verts)
        for f in pieces:
            assert _edges_closed(f), cat
            vol = sum(float(np.dot(verts[a], np.cross(verts[b], verts[c]))) for a, b, c in f) / 6
            assert vol > 0, cat


def test_solid_volumes_match_the_shapes():
    def volume(pieces):
        tot = 0.0
        for _, a, b in pieces:
            v = np.concatenate([a, b])
            tot += sum(float(np.dot(v[p], np.cross(v[q], v[r]))) for p, q, r in _loft_faces(len(a), False)) / 6
        return abs(tot)

    # the hammer is two boxes: exact
    k = (1.0, 1.0, 1.0)
    assert volume(make_solid_k("hammer", k)) == pytest.approx(0.26 * 0.024 * 0.028 + 0.030 * 0.110 * 0.030, rel=1e-9)
    # a round cross-section is a 24-gon: its area is (24/2)·sin(2π/24)·r²
    poly = 12 * math.sin(2 * math.pi / 24) / math.pi
    r, h = 0.075, 0.160
    kettle_body = make_solid_k("kettle", k)[0]
    assert volume([kettle_body]) == pytest.approx(poly * math.pi * r * r * h, rel=1e-9)


def test_the_solids_are_reproducible(tmp_path):
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    write_obj(a, make_solid_k("teapot", (0.9, 1.1, 1.0)))
    write_obj(b, make_solid_k("teapot", (0.9, 1.1, 1.0)))
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.skipif(not LAB.exists() and not os.environ.get("CI"),
                    reason="target/release/partdex-lab not built (cargo test --release --workspace --all-features)")
def test_eval_sim_mano_adds_the_success_columns(tmp_path):
    import sys

    out = subprocess.run(
        [str(LAB), "eval", "--only", "novel-kettle-00", "--seeds", "1", "--sim", "mano", "--sim-ground-truth", "1",
         "--python", sys.executable, "--dump", str(tmp_path / "dump.jsonl"), "--json", str(tmp_path / "r.json")],
        cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "Simulated grasp success" in out.stdout
    rows = json.loads((tmp_path / "r.json").read_text())["rows"]
    sim = {r["selection"]: r for r in rows if r["split"] == "all" and r["sim_requests"] > 0}
    assert set(sim) == {"consistency", "refined, E − pen.", "random part", "ground truth",
                        "refined, E − pen. − closure"}
    for r in sim.values():
        assert 0.0 <= r["sim_success"] <= r["sim_held"] <= 1.0
    # the dump's grasps and the verdicts the simulator gives them again
    lines = [json.loads(x) for x in (tmp_path / "dump.jsonl").read_text().splitlines()]
    assert lines[0]["kind"] == "hand" and len(lines[0]["segment"]) == 778
    grasps = [x for x in lines if x["kind"] == "grasp"]
    assert len(grasps) == sum(r["sim_requests"] for r in sim.values())
    again = subprocess.run([sys.executable, "-m", "partdex_tools.simulate", "--dump", str(tmp_path / "dump.jsonl")],
                           capture_output=True, text=True, timeout=600)
    verdicts = [json.loads(x) for x in again.stdout.splitlines()]
    ok = {r["selection"]: 0 for r in sim.values()}
    for g, v in zip(grasps, verdicts):
        ok[g["selection"]] += v["success"]
    for sel, r in sim.items():
        assert ok[sel] / r["sim_requests"] == pytest.approx(r["sim_success"])


def test_the_report_counts_flips_and_closure_bands(tmp_path, capsys):
    from partdex_tools import sim_report

    def g(i, sel, seed, res=None):
        return {"kind": "grasp", "id": i, "object": "o", "task": "use", "seed": seed, "split": "held-out object",
                "category": "mug", "selection": sel, "closure_residual": res}

    def v(i, ok):
        return {"id": i, "success": ok, "held": ok, "shallow": True, "failed_directions": [] if ok else ["-z"],
                "start_depth_mm": 1.0}

    grasps = [g(0, "consistency", 0, 0.9), g(1, "refined, E − pen.", 0, 0.1), g(2, "consistency", 1, None),
              g(3, "refined, E − pen.", 1, 0.6)]
    verdicts = [v(0, False), v(1, True), v(2, True), v(3, False)]
    dump = tmp_path / "d.jsonl"
    dump.write_text("".join(json.dumps(x) + "\n" for x in [{"kind": "hand"}] + grasps))
    dump.with_suffix(".verdicts.jsonl").write_text("".join(json.dumps(x) + "\n" for x in verdicts))
    assert sim_report.main(["--dump", str(dump)]) == 0
    out = capsys.readouterr().out
    assert "| held-out object | mug | 2 | 0 | 1 | 1 |" in out
    assert "| 0.00–0.25 | 1 | 100.0 % |" in out and "| no contact | 1 | 100.0 % |" in out
    assert "| ≥ 0.75 | 1 | 0.0 % |" in out


@pytest.mark.parametrize("hand, urdf, links", [
    ("leap_hand", "leap_hand_right.urdf", ["thumb_tip_head", "index_tip_head", "middle_tip_head", "ring_tip_head"]),
    ("allegro_hand", "allegro_hand_right.urdf", ["link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"]),
])
def test_the_shipped_robot_hands_load_in_mujoco_from_their_collision_files(hand, urdf, links):
    import mujoco

    path = ROOT / "weights" / "robots" / hand / urdf
    m = S.urdf_model(path)
    # 16 revolute joints with proper limits, no actuators yet; every collision mesh it names is shipped
    assert m.nq == 16 and m.nu == 0 and m.njnt == 16
    assert all(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE for j in range(m.njnt))
    assert all(m.jnt_range[j][0] < m.jnt_range[j][1] for j in range(m.njnt))
    assert m.ngeom > 0
    # the fingertip links retargeting follows (MuJoCo fuses these fixed-joint links into their parents)
    text = path.read_text()
    assert all(f'<link name="{n}"' in text for n in links)
