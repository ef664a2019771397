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
