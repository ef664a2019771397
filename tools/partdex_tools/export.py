"""Write a partdex model file (docs/FORMATS.md, "Model weights") from a reference checkpoint or a seeded init.

  export.py --config tiny --seed 1 --out model.safetensors [--dtype f32|f16|bf16]
  export.py --checkpoint run/ckpt.pt --out model.safetensors [--dtype f16] [--trained-on TEXT]

A checkpoint is ``torch.save`` of either a state_dict or a dict with ``state_dict`` and ``config``
(a registry name or a config dict). Prints the metadata and the tensor table it wrote.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

from partdex_ref.config import get_config, validate_config
from partdex_ref.io import synth_source_sha256, write_model
from partdex_ref.synth import synthesize


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--seed", type=int, help="seeded init through the weight synthesiser")
    src.add_argument("--checkpoint", type=Path, help="reference checkpoint (torch.save)")
    ap.add_argument("--config", help="registry config name (required with --seed)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--dtype", choices=["f32", "f16", "bf16"], default="f32")
    ap.add_argument("--text-encoder", default=None,
                    help="text encoder of the bank this model reads (default by text_dim)")
    ap.add_argument("--trained-on", default=None)
    ap.add_argument("--model-id", default=None)
    args = ap.parse_args(argv)

    extra = {}
    if args.seed is not None:
        if not args.config:
            ap.error("--seed needs --config")
        cfg = get_config(args.config)
        tensors = synthesize(cfg, args.seed)
        trained_on = args.trained_on or "untrained, seeded init"
        source = synth_source_sha256(cfg, args.seed)
        model_id = args.model_id or f"{args.config}-synth-s{args.seed}"
        extra["synth_seed"] = str(args.seed)
        extra["config_name"] = args.config
    else:
        import torch

        raw = args.checkpoint.read_bytes()
        ckpt = torch.load(args.checkpoint, map_location="cpu", weights_only=False)
        sd = ckpt.get("state_dict", ckpt)
        cfg = ckpt.get("config", args.config)
        if isinstance(cfg, str):
            extra["config_name"] = cfg
            cfg = get_config(cfg)
        if cfg is None:
            ap.error("checkpoint has no config; pass --config")
        validate_config(cfg)
        tensors = {k: v.detach().float().numpy() for k, v in sd.items() if not k.endswith("num_batches_tracked")}
        trained_on = args.trained_on or ckpt.get("trained_on", "unknown")
        source = hashlib.sha256(raw).hexdigest()
        model_id = args.model_id or args.checkpoint.stem
    text_encoder = args.text_encoder or {768: "bert-base-uncased", 384: "all-MiniLM-L6-v2"}.get(
        cfg["text_dim"], f"synthetic-{cfg['text_dim']}")
    rows = write_model(args.out, cfg, tensors, dtype=args.dtype, text_encoder=text_encoder,
                       trained_on=trained_on, source_sha256=source, model_id=model_id, extra=extra)
    print(f"wrote {args.out}")
    print(f"  format       partdex/1\n  model_id     {model_id}\n  text_encoder {text_encoder}")
    print(f"  trained_on   {trained_on}\n  source_sha256 {source}")
    print(f"  config       {json.dumps(cfg)}")
    total = 0
    print(f"  {'tensor':<64} {'dtype':<5} shape")
    for name, dt, shape in rows:
        total += math.prod(shape)
        print(f"  {name:<64} {dt:<5} {list(shape)}")
    print(f"  {len(rows)} tensors, {total} elements")
    return 0


if __name__ == "__main__":
    sys.exit(main())
