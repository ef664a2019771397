"""Reading and writing the project's safetensors files: model and description bank
(docs/FORMATS.md, "Model weights" and "Description bank"), hand (docs/MODEL.md, "Hand model")."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import torch
from safetensors import safe_open
from .st import save as save_file

from .config import SCHEDULE, config_json, tensor_specs, validate_config

MODEL_FORMAT = "partdex/1"
BANK_FORMAT = "partdex-bank/1"
DTYPES = {"f32": torch.float32, "f16": torch.float16, "bf16": torch.bfloat16}
# Tensors kept in f32 whatever --dtype says: statistics, not learned weights.
KEEP_F32_SUFFIXES = ("running_mean", "running_var", "normalizer.offset", "normalizer.scale")


def sha256_bytes(b: bytes) -> str:
    return hashlib.sha256(b).hexdigest()


def synth_source_sha256(cfg: dict, seed: int) -> str:
    """source_sha256 of a seeded init: sha256 of ``synth:{config_json}:seed={seed}``."""
    return sha256_bytes(f"synth:{config_json(cfg)}:seed={seed}".encode())


def write_model(path, cfg: dict, tensors: dict, *, dtype: str = "f32", text_encoder: str,
                trained_on: str, source_sha256: str, model_id: str, extra: dict = None,
                schedule: dict = None):
    """Write a model file; returns the list of (name, dtype, shape) rows written. ``schedule``:
    the metadata ``schedule`` (default the paper's ``SCHEDULE``)."""
    validate_config(cfg)
    target = DTYPES[dtype]
    out, rows = {}, []
    for spec in tensor_specs(cfg):
        if spec.name not in tensors:
            raise KeyError(f"tensor {spec.name} missing from the source")
        t = torch.as_tensor(np.asarray(tensors[spec.name], dtype=np.float32))
        if tuple(t.shape) != spec.shape:
            raise ValueError(f"tensor {spec.name}: shape {tuple(t.shape)}, expected {spec.shape}")
        keep = spec.name.endswith(KEEP_F32_SUFFIXES)
        t = t.contiguous() if keep else t.to(target).contiguous()
        out[spec.name] = t
        rows.append((spec.name, "f32" if keep else dtype, tuple(t.shape)))
    meta = {
        "format": MODEL_FORMAT,
        "config": config_json(cfg),
        "schedule": json.dumps(SCHEDULE if schedule is None else schedule, separators=(",", ":")),
        "text_encoder": text_encoder,
        "trained_on": trained_on,
        "source_sha256": source_sha256,
        "model_id": model_id,
    }
    meta.update(extra or {})
    save_file(out, str(path), metadata=meta)
    return rows


def read_model(path):
    """(config dict, schedule dict, metadata dict, {name: f32 numpy}) of a model file."""
    with safe_open(str(path), framework="pt") as f:
        meta = f.metadata()
        if meta.get("format") != MODEL_FORMAT:
            raise ValueError(f"{path}: format {meta.get('format')!r}, expected {MODEL_FORMAT!r}")
        tensors = {k: f.get_tensor(k).to(torch.float32).numpy() for k in f.keys()}
    return json.loads(meta["config"]), json.loads(meta["schedule"]), meta, tensors


def write_bank(path, entries: dict, texts: dict, *, text_encoder: str, text_dim: int, targets: dict = None):
    """Write a description bank: entries key -> [T_i, T_d] float array (stored f16).

    ``targets`` (optional): category -> task -> list of the part labels the task calls for,
    stored as the metadata ``targets`` (docs/FORMATS.md, "Description bank")."""
    out = {}
    for key, arr in entries.items():
        if key != key.lower():
            raise ValueError(f"bank key {key!r} must be lower-case")
        a = np.asarray(arr, dtype=np.float32)
        if a.ndim != 2 or a.shape[1] != text_dim or a.shape[0] < 1:
            raise ValueError(f"bank entry {key}: shape {a.shape}, expected [T>=1, {text_dim}]")
        out[key] = torch.from_numpy(a).to(torch.float16).contiguous()
    meta = {"format": BANK_FORMAT, "text_encoder": text_encoder, "text_dim": str(text_dim),
            "texts": json.dumps(texts, sort_keys=True, ensure_ascii=False)}
    if targets is not None:
        meta["targets"] = json.dumps(targets, sort_keys=True, ensure_ascii=False)
    save_file(out, str(path), metadata=meta)


def read_bank(path):
    with safe_open(str(path), framework="pt") as f:
        meta = f.metadata()
        return meta, {k: f.get_tensor(k).to(torch.float32).numpy() for k in f.keys()}


HAND_KEYS_F32 = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights")
HAND_KEYS_I32 = ("parents", "faces", "tip_vertex_ids", "wrist_boundary")


def write_hand(path, arrays: dict, *, name: str, side: str, license: str, extra: dict = None):
    out = {k: torch.from_numpy(np.ascontiguousarray(arrays[k], dtype=np.float32)) for k in HAND_KEYS_F32}
    out.update({k: torch.from_numpy(np.ascontiguousarray(arrays[k], dtype=np.int32)) for k in HAND_KEYS_I32})
    if "pose_limits" in arrays:  # optional [15, 3, 2] (docs/FORMATS.md, "Hand")
        out["pose_limits"] = torch.from_numpy(np.ascontiguousarray(arrays["pose_limits"], dtype=np.float32))
    meta = {"name": name, "side": side, "license": license}
    meta.update(extra or {})
    save_file(out, str(path), metadata=meta)


def read_hand(path):
    with safe_open(str(path), framework="pt") as f:
        return f.metadata(), {k: f.get_tensor(k).numpy() for k in f.keys()}
