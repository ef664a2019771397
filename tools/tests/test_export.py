"""tools/export.py writes model files (docs/FORMATS.md, "Model weights") that read back to the synthesised values."""

import json

import numpy as np
import torch

from partdex_tools import export
from partdex_ref.config import get_config
from partdex_ref.io import read_model
from partdex_ref.model import PartDexTOG, load_weights
from partdex_ref.synth import synthesize


def test_seeded_export_roundtrip(tmp_path, capsys):
    out = tmp_path / "m.safetensors"
    assert export.main(["--config", "tiny", "--seed", "3", "--out", str(out), "--dtype", "bf16"]) == 0
    printed = capsys.readouterr().out
    assert "eps_model.in_layers.0.weight" in printed and "bf16" in printed
    cfg, sched, meta, tensors = read_model(out)
    assert cfg == get_config("tiny") and sched["T"] == 100
    assert meta["format"] == "partdex/1" and meta["trained_on"] == "untrained, seeded init"
    assert len(meta["source_sha256"]) == 64
    ref = synthesize(cfg, 3)
    assert set(ref) == set(tensors)
    for k in ref:
        assert np.allclose(ref[k], tensors[k], rtol=1e-2, atol=1e-3), k
    assert np.array_equal(tensors["normalizer.scale"], ref["normalizer.scale"])  # kept f32


def test_checkpoint_export(tmp_path):
    cfg = get_config("tiny")
    m = PartDexTOG(cfg)
    load_weights(m, synthesize(cfg, 4))
    ck = tmp_path / "ck.pt"
    torch.save({"config": "tiny", "state_dict": m.state_dict(), "trained_on": "unit test"}, ck)
    out = tmp_path / "m.safetensors"
    assert export.main(["--checkpoint", str(ck), "--out", str(out)]) == 0
    _, _, meta, tensors = read_model(out)
    assert meta["trained_on"] == "unit test" and json.loads(meta["config"]) == cfg
    assert "obj_encoder.sa.0.mlp.0.bn.num_batches_tracked" not in tensors
    assert np.array_equal(tensors["cond_proj.weight"], m.state_dict()["cond_proj.weight"].numpy())


def test_rewriting_a_tensor_file_leaves_a_process_that_maps_it_with_the_old_bytes(tmp_path):
    """The writer renames a new file over the old one: a reader that maps the old file (the
    engine and ``partdex-infer eval`` do) keeps its bytes. 2026-12-21: ``make_dataset.py``
    rewrote ``weights/eval/ground-truth.safetensors`` in place while an eval mapped it, and the
    eval's ground-truth columns came from the other split. Same-length contents, so the old
    in-place write would change the mapped bytes instead of truncating them."""
    import mmap

    from partdex_ref.st import save

    path = tmp_path / "t.safetensors"
    save({"x": np.zeros(4096, np.float32)}, path, metadata={"v": "1"})
    with open(path, "rb") as f:
        mapped = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    before = bytes(mapped)
    save({"x": np.ones(4096, np.float32)}, path, metadata={"v": "2"})
    assert bytes(mapped) == before
    mapped.close()
    after = path.read_bytes()
    assert len(after) == len(before) and after != before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.safetensors"]
