"""Descriptions, prompts and the description bank."""

import json
from pathlib import Path

import numpy as np

from partdex_tools import build_bank, describe, same_floats
from partdex_ref.io import read_bank

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "weights" / "descriptions-minilm.safetensors"


def test_descriptions_schema():
    files = sorted((ROOT / "tools" / "descriptions").glob("*.json"))
    from partdex_tools import make_objects

    assert {f.stem for f in files} == set(make_objects.BUILDERS) and len(files) == 18
    for f in files:
        d = json.loads(f.read_text())
        assert {"hold", "liftup", "use"} <= set(d["tasks"]), f
        assert set(d["parts"]) == set(d["part_labels"]) and set(d["targets"]) == set(d["tasks"])
        assert all(t in d["part_labels"] for t in d["targets"].values())
        for texts in list(d["tasks"].values()) + list(d["parts"].values()):
            assert len(texts) >= 3 and len(set(texts)) == len(texts) and all(len(t) > 40 for t in texts)


def test_bank_keys_metadata_and_regeneration(tmp_path):
    meta, entries = read_bank(SHIPPED)
    assert meta["format"] == "partdex-bank/1" and meta["text_encoder"] == "all-MiniLM-L6-v2" and meta["text_dim"] == "384"
    texts = json.loads(meta["texts"])
    assert set(texts) == set(entries) and "cat/mug/use/0" in entries and "part/bottle/body surface/2" in entries
    assert all(k == k.lower() for k in entries) and all(v.shape[1] == 384 and v.shape[0] >= 3 for v in entries.values())
    out = tmp_path / "bank.safetensors"
    build_bank.main(["--out", str(out)])
    # the same bytes on the machine that made it; the last bits may move on another CPU
    same, what = same_floats.compare(str(SHIPPED), str(out))
    assert same, what


def test_same_floats_accepts_last_bit_moves_and_refuses_real_changes(tmp_path):
    from partdex_ref.st import save

    rng = np.random.default_rng(0)
    base = {"a": rng.normal(size=(8, 16)).astype(np.float16), "b": rng.normal(size=(4,)).astype(np.float32)}
    paths = {}

    def write(name, tensors, meta=None):
        paths[name] = str(tmp_path / f"{name}.safetensors")
        save(tensors, paths[name], metadata=meta or {"m": "1"})

    write("base", base)
    write("copy", dict(base))
    assert same_floats.compare(paths["base"], paths["copy"]) == (True, "the same bytes")
    nudged = {k: np.nextafter(v, np.inf) for k, v in base.items()}  # every value one ulp up
    write("nudged", nudged)
    assert same_floats.compare(paths["base"], paths["nudged"])[0]
    for name, tensors, meta in [
        ("moved", {**base, "a": base["a"] + np.float16(0.05) * np.abs(base["a"]).max()}, None),
        ("renamed", {"a": base["a"], "c": base["b"]}, None),
        ("retyped", {**base, "b": base["b"].astype(np.float64)}, None),
        ("meta", base, {"m": "2"}),
    ]:
        write(name, tensors, meta)
        same, what = same_floats.compare(paths["base"], paths[name])
        assert not same, (name, what)


def test_embeddings_distinguish_descriptions():
    _, e = read_bank(SHIPPED)
    a, b = e["cat/mug/use/0"][0], e["cat/knife/use/0"][0]  # [CLS] rows
    assert not np.allclose(a, b)


def test_prompt_templates_fill(capsys):
    assert describe.main(["mug", "--dry-run", "--parts", "handle"]) == 0
    out = capsys.readouterr().out
    assert "Object category: mug" in out and "Task: hold" in out and "Part: handle" in out and "{" not in out.split("JSON")[0]
