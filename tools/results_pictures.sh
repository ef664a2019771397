#!/usr/bin/env bash
# Pictures of docs/RESULTS.md: `partdex-infer once` on shipped sample objects with the
# six-category model (weights/partdex-compact-synth.safetensors, the default until 2026-12-17; seed 0, default samples, default refinement): one PNG per object × task in docs/results/
# (and the same candidate before refinement for three of them), and a Markdown row
# of the selected part and every candidate's E on stdout.
# Usage: bash tools/results_pictures.sh   (after cargo build --release)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bin=target/release/partdex-infer
out=docs/results
mkdir -p "$out"
tmp=$(mktemp -d)
for pair in mug:use mug:hold knife:use scissors:use pen:hold trigger_sprayer:hold bottle:hold bottle:use; do
  obj=${pair%%:*}; task=${pair##*:}
  "$bin" once "weights/objects/$obj.ply" --task "$task" --weights weights/partdex-compact-synth.safetensors --out "$tmp/$obj-$task" > "$tmp/$obj-$task.json" 2>/dev/null
  case "$pair" in mug:hold|bottle:use) ;; *) cp "$tmp/$obj-$task/grasp.png" "$out/$obj-$task.png" ;; esac
  # before/after refinement (docs/ENGINE.md, "Refinement") for three objects
  case "$pair" in mug:use|knife:use|trigger_sprayer:hold)
    if [ -f "$tmp/$obj-$task/grasp-unrefined.png" ]; then
      cp "$tmp/$obj-$task/grasp-unrefined.png" "$out/$obj-$task-unrefined.png"
    fi ;;
  esac
  python3 - "$tmp/$obj-$task.json" "$obj" "$task" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
b = d["best"]
print(f"| {sys.argv[2]} | {sys.argv[3]} | {b['label']} | {b['e']:.3f} | " +
      ", ".join(f"{c['label']} {c['e']:.2f}" for c in d["candidates"]) + " |")
PY
done
rm -rf "$tmp"
# palette-compress (the runtime writes plain PNGs): ~20 KB instead of ~1.4 MB each
tools/.venv/bin/python - <<'PY'
import glob
from PIL import Image
for f in glob.glob("docs/results/*.png"):
    Image.open(f).convert("RGB").quantize(colors=128).save(f, optimize=True)
PY
