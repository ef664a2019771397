#!/usr/bin/env bash
# Pictures of docs/RESULTS.md: `partdex-infer once` on shipped sample objects (seed 0, default
# samples, default refinement): one PNG per object × task in docs/results/ (and, where asked, the
# same candidate before refinement), and a Markdown row of the selected part and every
# candidate's E on stdout. Two sets:
#   - the six-category model (weights/partdex-compact-synth.safetensors, the default until
#     2026-12-17) on objects of its own categories, with the paper's max-E part rule it ran
#     with then ("Pictures (the six-category model)");
#   - the default model (weights/partdex-compact-wide.safetensors) on the samples of its four
#     held-out categories and on two partial views ("Pictures (the default model)"), as
#     docs/results/wide-*.png.
# Usage: bash tools/results_pictures.sh   (after cargo build --release)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bin=target/release/partdex-infer
out=docs/results
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# picture WEIGHTS PLY TASK NAME KEEP [ONCE FLAGS...]: runs `once` (with the extra flags), copies grasp.png to $out/NAME.png (KEEP has
# "png") and grasp-unrefined.png to $out/NAME-unrefined.png (KEEP has "unrefined"), prints the row.
picture() {
  local weights=$1 ply=$2 task=$3 name=$4 keep=$5
  shift 5
  "$bin" once "$ply" --task "$task" --weights "$weights" --out "$tmp/$name" "$@" > "$tmp/$name.json" 2>/dev/null
  case "$keep" in *png*) cp "$tmp/$name/grasp.png" "$out/$name.png" ;; esac
  case "$keep" in *unrefined*)
    if [ -f "$tmp/$name/grasp-unrefined.png" ]; then cp "$tmp/$name/grasp-unrefined.png" "$out/$name-unrefined.png"; fi ;;
  esac
  python3 - "$tmp/$name.json" "$(basename "$ply" .ply)" "$task" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
b = d["best"]
print(f"| {sys.argv[2]} | {sys.argv[3]} | {b['label']} | {b['e']:.3f} | " +
      ", ".join(f"{c['label']} {c['e']:.2f}" for c in d["candidates"]) + " |")
PY
}

six=weights/partdex-compact-synth.safetensors
echo "six-category model ($six):"
for pair in mug:use:png,unrefined mug:hold:- knife:use:png,unrefined scissors:use:png pen:hold:png \
            trigger_sprayer:hold:png,unrefined bottle:hold:png bottle:use:-; do
  IFS=: read -r obj task keep <<< "$pair"
  # the part rule that model ran with (docs/results/record.md, "Pictures (the six-category model)")
  picture "$six" "weights/objects/$obj.ply" "$task" "$obj-$task" "$keep" --part-rule max-e
done

wide=weights/partdex-compact-wide.safetensors
echo "default model ($wide):"
for pair in kettle:use hammer:use pliers:use marker:use views/mug-handle-front:use views/mug-handle-back:use; do
  IFS=: read -r obj task <<< "$pair"
  picture "$wide" "weights/objects/$obj.ply" "$task" "wide-$(basename "$obj")-$task" png
done

# palette-compress (the runtime writes plain PNGs): ~20 KB instead of ~1.4 MB each
tools/.venv/bin/python - <<'PY'
import glob
from PIL import Image
for f in glob.glob("docs/results/*.png"):
    Image.open(f).convert("RGB").quantize(colors=128).save(f, optimize=True)
PY
