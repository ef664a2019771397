"""A deterministic safetensors writer.

The ``safetensors`` package serialises ``__metadata__`` through a hash map, so the header's key
order (and therefore the file's bytes) changes from run to run. This writer emits the same bytes
for the same input: header keys sorted, tensors ordered by element size (widest first, which
keeps every tensor aligned to its element size) then by name, header padded with spaces to a
multiple of 8. The files are ordinary safetensors files.
"""

from __future__ import annotations

import json
import os
import struct

import numpy as np
import torch

_DT = {np.dtype("float64"): ("F64", 8), np.dtype("float32"): ("F32", 4), np.dtype("int32"): ("I32", 4),
       np.dtype("int64"): ("I64", 8), np.dtype("float16"): ("F16", 2), np.dtype("uint16"): ("U16", 2),
       np.dtype("uint8"): ("U8", 1)}


def _raw(v):
    """(dtype tag, element size, shape, little-endian bytes) of a numpy array or torch tensor."""
    if isinstance(v, torch.Tensor):
        if v.dtype == torch.bfloat16:
            return "BF16", 2, list(v.shape), v.contiguous().view(torch.uint16).numpy().astype("<u2").tobytes()
        v = v.detach().cpu().numpy()
    a = np.ascontiguousarray(v)
    tag, size = _DT[a.dtype]
    return tag, size, list(a.shape), a.astype(a.dtype.newbyteorder("<")).tobytes()


def save(tensors: dict, path, metadata: dict = None) -> None:
    """Write ``tensors`` (name -> numpy array or torch tensor) and string ``metadata`` to ``path``."""
    items = [(name,) + _raw(v) for name, v in tensors.items()]
    items.sort(key=lambda it: (-it[2], it[0]))
    header, blobs, off = {}, [], 0
    for name, tag, _, shape, data in items:
        header[name] = {"dtype": tag, "shape": shape, "data_offsets": [off, off + len(data)]}
        blobs.append(data)
        off += len(data)
    if metadata:
        header["__metadata__"] = {k: str(metadata[k]) for k in sorted(metadata)}
    text = json.dumps(header, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode()
    text += b" " * (-len(text) % 8)
    write_replacing(path, [struct.pack("<Q", len(text)), text, *blobs])


def write_replacing(path, parts) -> None:
    """Write the byte strings ``parts`` to a new file beside ``path`` and rename it over ``path``;
    the old file is never rewritten in place, so a process that has it open or mapped (the engine
    and ``partdex-infer eval`` map tensor files, whose contract forbids truncating them while
    open; ``eval`` reads a split's PLYs one by one) keeps reading the old bytes."""
    path = os.fspath(path)
    tmp = f"{path}.tmp-{os.getpid()}"
    try:
        with open(tmp, "wb") as f:
            for b in parts:
                f.write(b)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
