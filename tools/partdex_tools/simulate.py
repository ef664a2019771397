"""Does the grasp hold? The MuJoCo grasp-success test of docs/SIMULATION.md.

Reads the grasps that ``partdex-lab eval --dump FILE`` writes (JSON lines: a ``hand`` line, one
``object`` line per object, one ``grasp`` line per grasp) and simulates each grasp on the
MANO-format hand:

- the hand: one body per joint of the kinematic tree, posed as the grasp poses it, each with one
  convex hull of the posed mesh's vertices it skins most (its segment); the wrist (joint 0) is
  fixed in place, every other joint is three hinges (the joint's closing axis and two axes
  across it) driven by force-limited position actuators;
- the object: a free body made of the convex pieces of its solid (the ``.obj`` beside its PLY,
  docs/DATASET.md, "Object solids"), or of the eval's voxel boxes when it has no solid;
- the test: without gravity, the object held in place (as a table would hold it), the
  fingers squeeze (each closing hinge's target ramps to ``SETTINGS["squeeze_rad"]`` past the
  grasp) for ``settle_s``; the object is let go and, from that state, gravity
  pulls along each of the six axis directions in turn for ``gravity_s``. The grasp *holds* when
  in every direction the object's centre of mass moved less than ``max_move_m`` and the object
  turned less than ``max_turn_deg`` from where it started; it *succeeds* when it holds and the
  answer's penetration depth (measured by the eval) is at most ``max_penetration_mm``: a hand
  sunk into the object wedges it in simulation.

Single-threaded and deterministic: the same dump gives the same numbers. Writes one JSON line per
grasp (``--out``) and prints progress to stderr.

  tools/.venv/bin/python tools/simulate.py --dump FILE --out RESULTS [--only ID] [--frames DIR]
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

# Every setting of the test, in one place (docs/SIMULATION.md, "Settings" prints this table).
SETTINGS = {
    "timestep_s": 0.002,
    "integrator": "implicitfast",
    "solver": "Newton",
    "iterations": 100,
    "cone": "elliptic",
    "condim": 4,
    "friction": 1.0,  # sliding, hand and object alike (MuJoCo takes the larger of the pair)
    "torsional_friction": 0.01,  # m
    "object_density_kg_m3": 500.0,
    "hand_density_kg_m3": 1000.0,
    "squeeze_rad": 0.2,  # past the grasp's angle, about each joint's closing axis
    "kp_nm_per_rad": 5.0,  # position gain of every hinge
    "force_limit_nm": 1.0,  # torque bound of every hinge actuator
    "damping_nms_per_rad": 0.02,
    "armature_kgm2": 1e-4,
    "settle_s": 0.3,  # squeeze, no gravity
    "gravity_m_s2": 9.81,
    "gravity_s": 1.0,  # per direction
    "max_move_m": 0.02,
    "max_turn_deg": 15.0,
    "max_penetration_mm": 5.0,
}
DIRECTIONS = {"-z": (0, 0, -1), "+z": (0, 0, 1), "-x": (-1, 0, 0), "+x": (1, 0, 0), "-y": (0, -1, 0),
              "+y": (0, 1, 0)}


# ---------------------------------------------------------------------------------------------
# Geometry


def rodrigues(r):
    """Rotation matrix of the axis-angle ``r`` (3,)."""
    r = np.asarray(r, dtype=float)
    a = math.sqrt(float(r @ r))
    if a < 1e-12:
        return np.eye(3)
    k = r / a
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * (kx @ kx)


def quat_of(m):
    """Unit quaternion (w, x, y, z) of the rotation matrix ``m``."""
    m = np.asarray(m, dtype=float)
    t = m[0, 0] + m[1, 1] + m[2, 2]
    if t > 0:
        s = 2 * math.sqrt(t + 1)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    else:
        i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * math.sqrt(1 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0] * 4
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)


def turn_deg(q0, q1):
    """Angle (degrees) between two unit quaternions' rotations."""
    d = min(1.0, abs(float(np.dot(q0, q1))))
    return math.degrees(2 * math.acos(d))


def read_obj(path: Path):
    """The convex pieces of an object solid (``o`` groups of a Wavefront OBJ): [vertices [n, 3]]."""
    pieces, cur = [], None
    for line in Path(path).read_text().splitlines():
        if line.startswith("o "):
            cur = []
            pieces.append(cur)
        elif line.startswith("v "):
            if cur is None:
                cur = []
                pieces.append(cur)
            cur.append([float(x) for x in line.split()[1:4]])
    return [np.array(p) for p in pieces if len(p) >= 4]


def box_vertices(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


# ---------------------------------------------------------------------------------------------
# Scenes: a fixed root with a tree of hinged bodies, and a free object


class Body:
    """One body of the hand's tree: world pose at the grasp (``pos``, rotation ``rot``), the hull
    vertices it carries (world, at the grasp), its hinges (world axes through ``pos``) with their
    targets (rad, relative to the grasp), and its parent's index (-1: the fixed root)."""

    def __init__(self, parent, pos, rot, hull, hinges=(), targets=()):
        self.parent, self.pos, self.rot = parent, np.asarray(pos, float), np.asarray(rot, float)
        # one vertex array, or a list of them (one convex piece each)
        self.hulls = [np.asarray(h, float) for h in hull] if isinstance(hull, list) else [np.asarray(hull, float)]
        self.hinges, self.targets = [np.asarray(h, float) for h in hinges], list(targets)


def _fmt(a):
    return " ".join(f"{float(x):.9g}" for x in np.ravel(a))


def scene_xml(bodies, pieces, settings=SETTINGS):
    """The MJCF model of a hand tree ``bodies`` (parents before children) holding an object made
    of the convex ``pieces`` (vertices in the object's frame, which starts at the world's)."""
    s = settings
    fr = f"{s['friction']} {s['torsional_friction']} 0.0001"
    xml = ['<mujoco model="partdex-grasp">',
           f'<option timestep="{s["timestep_s"]}" gravity="0 0 0" integrator="{s["integrator"]}" '
           f'solver="{s["solver"]}" iterations="{s["iterations"]}" cone="{s["cone"]}"/>',
           '<compiler angle="radian"/>',
           '<visual><headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6"/></visual>', "<asset>"]
    for i, b in enumerate(bodies):
        for k, h in enumerate(b.hulls):
            xml.append(f'<mesh name="h{i}_{k}" vertex="{_fmt((h - b.pos) @ b.rot)}"/>')
    for i, p in enumerate(pieces):
        xml.append(f'<mesh name="o{i}" vertex="{_fmt(p)}"/>')
    xml += ["</asset>", "<worldbody>", '<body name="object"><freejoint name="object"/>']
    for i in range(len(pieces)):
        xml.append(f'<geom type="mesh" mesh="o{i}" density="{s["object_density_kg_m3"]}" contype="0" '
                   f'conaffinity="1" condim="{s["condim"]}" friction="{fr}" rgba="0.25 0.5 0.85 1"/>')
    xml.append("</body>")
    children = {i: [] for i in range(-1, len(bodies))}
    for i, b in enumerate(bodies):
        children[b.parent].append(i)
    actuators = []

    def emit(i):
        b = bodies[i]
        if b.parent < 0:
            pos, rot = b.pos, b.rot
        else:
            p = bodies[b.parent]
            pos, rot = p.rot.T @ (b.pos - p.pos), p.rot.T @ b.rot
        xml.append(f'<body name="b{i}" pos="{_fmt(pos)}" quat="{_fmt(quat_of(rot))}">')
        for k, (axis, target) in enumerate(zip(b.hinges, b.targets)):
            name = f"b{i}h{k}"
            xml.append(f'<joint name="{name}" type="hinge" axis="{_fmt(b.rot.T @ axis)}" '
                       f'damping="{s["damping_nms_per_rad"]}" armature="{s["armature_kgm2"]}"/>')
            actuators.append((name, target))
        if not b.hulls:  # a segment without vertices: a small mass so that its joints compile
            xml.append('<inertial pos="0 0 0" mass="0.001" diaginertia="1e-8 1e-8 1e-8"/>')
        for k in range(len(b.hulls)):
            xml.append(f'<geom type="mesh" mesh="h{i}_{k}" density="{s["hand_density_kg_m3"]}" contype="1" '
                       f'conaffinity="0" condim="{s["condim"]}" friction="{fr}" rgba="0.9 0.7 0.55 1"/>')
        for c in children[i]:
            emit(c)
        xml.append("</body>")

    for r in children[-1]:
        emit(r)
    xml += ["</worldbody>", "<actuator>"]
    f = s["force_limit_nm"]
    for name, _ in actuators:
        xml.append(f'<position name="{name}" joint="{name}" kp="{s["kp_nm_per_rad"]}" '
                   f'forcelimited="true" forcerange="{-f} {f}"/>')
    xml += ["</actuator>", "</mujoco>"]
    return "\n".join(xml), [t for _, t in actuators]


class Camera:
    """Pictures of the test with MuJoCo's offscreen renderer (EGL, headless): ``shots`` receives
    (title, RGB image) pairs. ``None`` where no OpenGL context can be made."""

    def __init__(self, model, shots):
        import mujoco

        self.shots, self.renderer = shots, mujoco.Renderer(model, 240, 320)
        self.cam = mujoco.MjvCamera()
        self.cam.distance, self.cam.azimuth, self.cam.elevation = 0.5, 135.0, -25.0

    @staticmethod
    def make(model, shots):
        if shots is None:
            return None
        try:
            return Camera(model, shots)
        except Exception as e:  # no OpenGL context on this machine: no pictures, said once
            print(f"simulate: no pictures ({e})", file=sys.stderr)
            return None

    def shoot(self, data, lookat, title):
        self.cam.lookat[:] = lookat
        self.renderer.update_scene(data, self.cam)
        self.shots.append((title, self.renderer.render().copy()))


def simulate(bodies, pieces, settings=SETTINGS, shots=None):
    """Squeeze, then gravity along each of ``DIRECTIONS``: per direction the object's centre-of-
    mass displacement (m) and turn (degrees) from its start, and ``start_depth_m``: how deep the
    hand's pieces start inside the object's (MuJoCo's deepest contact). ``shots``: a list that receives
    (title, image) pictures of the start, the squeeze and each direction's end."""
    import mujoco

    xml, targets = scene_xml(bodies, pieces, settings)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    obj = model.body("object").id
    mujoco.mj_forward(model, data)
    com0, q0 = data.xipos[obj].copy(), data.xquat[obj].copy()
    # how deep the hand's pieces start inside the object's (MuJoCo's contact distance)
    depth = max([0.0] + [-float(c.dist) for c in data.contact[:data.ncon]])
    cam = Camera.make(model, shots)
    if cam:
        cam.shoot(data, com0, "start")
    dt = settings["timestep_s"]
    n = int(round(settings["settle_s"] / dt))
    targets = np.asarray(targets, float)
    qpos0 = data.qpos[:7].copy()
    for step in range(n):  # the squeeze ramps up over the first half of the settling time
        data.ctrl[:] = targets * min(1.0, 2.0 * (step + 1) / n)
        mujoco.mj_step(model, data)
        # the object is held where it is while the fingers close (as a table would hold it)
        data.qpos[:7], data.qvel[:6] = qpos0, 0.0
    mujoco.mj_forward(model, data)
    settled = copy.copy(data)
    if cam:
        cam.shoot(data, com0, "squeezed")
    out = {}
    for name, d in DIRECTIONS.items():
        data = copy.copy(settled)
        model.opt.gravity[:] = np.asarray(d, float) * settings["gravity_m_s2"]
        n = int(round(settings["gravity_s"] / dt))
        for step in range(n):
            mujoco.mj_step(model, data)
            if cam and name == "-z" and step + 1 == n // 4:
                cam.shoot(data, com0, f"gravity -z, {(step + 1) * dt:.2f} s")
        if cam:
            cam.shoot(data, com0, f"gravity {name}, {n * dt:.1f} s")
        out[name] = (float(np.linalg.norm(data.xipos[obj] - com0)), turn_deg(q0, data.xquat[obj]))
    model.opt.gravity[:] = 0
    out["start_depth_m"] = depth
    return out


def verdict(per_dir, penetration_mm, settings=SETTINGS):
    """The result line of one grasp from ``simulate``'s per-direction (move m, turn °) and the
    eval's penetration (mm)."""
    per_dir = dict(per_dir)
    depth = per_dir.pop("start_depth_m", 0.0)
    move = max(m for m, _ in per_dir.values())
    turn = max(t for _, t in per_dir.values())
    failed = [k for k, (m, t) in per_dir.items()
              if not (m < settings["max_move_m"] and t < settings["max_turn_deg"])]
    held = not failed
    shallow = penetration_mm <= settings["max_penetration_mm"]
    # the translation criterion alone (as tests that ignore how far the object turns count)
    kept = all(m < settings["max_move_m"] for m, _ in per_dir.values())
    return {"success": held and shallow, "held": held, "shallow": shallow, "kept_within_move": kept,
            "penetration_mm": round(float(penetration_mm), 4), "worst_move_cm": round(move * 100, 4),
            "worst_turn_deg": round(turn, 4), "failed_directions": failed,
            "start_depth_mm": round(depth * 1e3, 4)}


# ---------------------------------------------------------------------------------------------
# The MANO-format hand


class ManoHand:
    """The hand line of a dump: parents (16), per vertex its segment (the joint that skins it
    most), the rest keypoints (16 joints then the 5 tips, MANO order) and the closing axes."""

    def __init__(self, line: dict):
        self.parents = list(line["parents"])
        self.segment = np.asarray(line["segment"], dtype=np.int64)
        rest = np.asarray(line["rest_keypoints"], dtype=float)
        self.axes = closing_axes(self.parents, rest)


def closing_axes(parents, rest):
    """Per joint 1..15 the rest-frame axis that curls the segment toward the palm: the bone's
    direction (to the child joint, or the tip after the last) crossed with the palm normal (the
    normal of the wrist, index and pinky knuckles: −y for the right hands of MANO's frame)."""
    wrist, index, pinky = rest[0], rest[1], rest[7]
    n = np.cross(index - wrist, pinky - wrist)
    n /= np.linalg.norm(n)
    child = {p: j for j, p in enumerate(parents) if p > 0}
    tip_of_chain = {3: 17, 6: 18, 9: 20, 12: 19, 15: 16}  # last joint → its tip (MANO tip order)
    axes = np.zeros((16, 3))
    for j in range(1, 16):
        end = rest[child[j]] if j in child else rest[tip_of_chain[j]]
        a = np.cross(end - rest[j], n)
        if np.linalg.norm(a) < 1e-9:  # a bone along the palm normal: any axis across it
            a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        axes[j] = a / np.linalg.norm(a)
    return axes


# Convex pieces per hand segment (docs/SIMULATION.md, "The MANO-format hand"): the palm is cut
# into a 3 × 3 grid across its two longest directions, each finger segment into 2 along its
# length, so that the hulls follow the cupped palm and the bent joints instead of filling them.
PALM_PIECES = (3, 3)
FINGER_PIECES = (2, 1)
PIECE_OVERLAP_M = 0.002


def split_segment(local, rot, pieces):
    """Cut one segment's vertices (``local``: relative to its joint, world axes) into convex
    pieces: a grid of ``pieces`` cells along its principal directions (each cell grown by
    ``PIECE_OVERLAP_M`` so that neighbours overlap); cells with fewer than 8 vertices join none,
    and a segment with a flat cell stays whole."""
    if len(local) < 4:  # no hull: the segment collides with nothing
        return []
    if len(local) < 8:
        return [local]
    centred = local - local.mean(0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    coords = centred @ vt.T
    out = []
    na, nb = pieces
    ea = np.quantile(coords[:, 0], np.linspace(0, 1, na + 1))
    eb = np.quantile(coords[:, 1], np.linspace(0, 1, nb + 1))
    o = PIECE_OVERLAP_M
    for i in range(na):
        for k in range(nb):
            sel = ((coords[:, 0] >= ea[i] - o) & (coords[:, 0] <= ea[i + 1] + o)
                   & (coords[:, 1] >= eb[k] - o) & (coords[:, 1] <= eb[k + 1] + o))
            if sel.sum() >= 8:
                out.append(local[sel])
    # a flat cell makes a degenerate hull: then the segment stays one piece
    thin = any(np.linalg.svd(c - c.mean(0), compute_uv=False)[-1] / math.sqrt(len(c)) < 0.0005 for c in out)
    return [local] if thin or not out else out


def mano_bodies(hand: ManoHand, rec: dict, settings=SETTINGS):
    """The hand tree of one grasp: global rotations from θ along the tree, posed joints and
    vertices from the dump."""
    theta = np.asarray(rec["theta"], float).reshape(16, 3)
    joints = np.asarray(rec["joints"], float)
    verts = np.asarray(rec["verts"], float)
    g = [None] * 16
    bodies = []
    for j in range(16):
        r = rodrigues(theta[j])
        g[j] = r if hand.parents[j] < 0 else g[hand.parents[j]] @ r
        hull = split_segment(verts[hand.segment == j] - joints[j], g[j], PALM_PIECES if j == 0 else
                             FINGER_PIECES)
        hull = [h + joints[j] for h in hull]
        if j == 0:
            bodies.append(Body(-1, joints[0], g[0], hull))
            continue
        a = g[j] @ hand.axes[j]
        b = np.cross(a, g[j][:, 0] if abs(g[j][:, 0] @ a) < 0.9 else g[j][:, 1])
        b /= np.linalg.norm(b)
        c = np.cross(a, b)
        bodies.append(Body(hand.parents[j], joints[j], g[j], hull, hinges=(a, b, c),
                           targets=(settings["squeeze_rad"], 0.0, 0.0)))
    return bodies


def urdf_model(urdf: Path):
    """A robot hand's URDF (``weights/robots/<hand>/``) as a MuJoCo model of its collision
    geometry: visuals discarded (they are not shipped), meshes from ``meshes/collision/`` beside
    it, inertias balanced (Allegro's links fail MuJoCo's A + B ≥ C check as written). The first
    step of the robot-hand test (docs/SIMULATION.md, "Not yet")."""
    import re

    import mujoco

    urdf = Path(urdf).resolve()
    mesh_dir = urdf.parent / "meshes" / "collision"
    compiler = (f'<mujoco><compiler discardvisual="true" balanceinertia="true" meshdir="{mesh_dir}/" '
                'strippath="true"/></mujoco>')
    text, n = re.subn(r"(<robot\b[^>]*>)", lambda m: m.group(1) + compiler, urdf.read_text(), count=1)
    if n != 1:
        raise SystemExit(f"{urdf}: no <robot> element")
    return mujoco.MjModel.from_xml_string(text)


def object_pieces(line: dict, base: Path):
    """The convex pieces of one dump object: its solid's OBJ, else its voxel boxes."""
    if line.get("mesh"):
        pieces = read_obj(base / line["mesh"] if not Path(line["mesh"]).is_absolute() else Path(line["mesh"]))
    else:
        pieces = [box_vertices(lo, hi) for lo, hi in line["boxes"]]
    if not pieces:
        raise SystemExit(f"object {line['name']}: its solid has no convex piece of 4 or more vertices")
    return pieces


def run(dump: Path, out, only=None, frames_dir=None, log=lambda s: None, settings=SETTINGS, every=1):
    """Simulate every grasp of ``dump`` (every ``every``-th one); one result line per grasp to
    ``out`` (a text stream)."""
    hand, objects, n, t0 = None, {}, 0, time.time()
    held = 0
    with open(dump) as f:
        for raw in f:
            line = json.loads(raw)
            kind = line.get("kind")
            if kind == "hand":
                hand = ManoHand(line)
            elif kind == "object":
                objects[line["name"]] = object_pieces(line, dump.parent)
            elif kind == "grasp":
                if (only is not None and line["id"] not in only) or line["id"] % every:
                    continue
                if hand is None or line["object"] not in objects:
                    raise SystemExit(f"{dump}: grasp {line['id']} before its hand or object line")
                shots = [] if frames_dir is not None else None
                bodies = mano_bodies(hand, line, settings)
                per_dir = simulate(bodies, objects[line["object"]], settings, shots=shots)
                res = {"id": line["id"], **verdict(per_dir, line["penetration_mm"], settings)}
                out.write(json.dumps(res) + "\n")
                out.flush()
                n += 1
                held += res["success"]
                if shots:
                    from .sim_pictures import strip
                    strip(frames_dir / f"grasp-{line['id']}.png", line, shots, res)
                if n % 20 == 0:
                    log(f"simulated {n} grasps, {held} succeeded, {(time.time() - t0) / n:.2f} s each")
    log(f"simulated {n} grasps, {held} succeeded, {time.time() - t0:.0f} s")
    return n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dump", type=Path, required=True, help="the grasps (partdex-lab eval --dump FILE)")
    ap.add_argument("--out", type=Path, default=None, help="result lines (default: standard output)")
    ap.add_argument("--only", type=int, action="append", default=None, help="simulate only this grasp id")
    ap.add_argument("--frames", type=Path, default=None, help="also draw a strip of the test per grasp here")
    ap.add_argument("--settings", action="store_true", help="print the settings table (Markdown) and exit")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="change one setting (a sensitivity study; the verdicts are then not the test's)")
    ap.add_argument("--every", type=int, default=1, help="simulate only the grasps whose id is a multiple of this")
    args = ap.parse_args(argv)
    settings = dict(SETTINGS)
    for kv in args.set:
        key, _, value = kv.partition("=")
        if key not in SETTINGS:
            raise SystemExit(f"--set {kv}: no setting `{key}` (--settings lists them)")
        settings[key] = type(SETTINGS[key])(value)
    if args.every < 1:
        raise SystemExit("--every: at least 1")
    if args.settings:
        print("| setting | value |\n|---|---|")
        for k, v in SETTINGS.items():
            print(f"| `{k}` | {v} |")
        return 0
    log = lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    if args.frames is not None:
        args.frames.mkdir(parents=True, exist_ok=True)
    if args.out is None:
        run(args.dump, sys.stdout, args.only, args.frames, log, settings, args.every)
    else:
        with open(args.out, "w") as out:
            run(args.dump, out, args.only, args.frames, log, settings, args.every)
    return 0


if __name__ == "__main__":
    sys.exit(main())
