#!/usr/bin/env bash
# Side-by-side speed of partdex and the PyTorch baselines on this machine, in one go (docs/PERFORMANCE.md).
# Runs the Rust bench and both baselines alternately for the same requests and prints the ratios.
#   bash tools/compare.sh [SWEEP] [REPS]          e.g. bash tools/compare.sh 5x1,3x4 5
# Against an earlier partdex instead: builds REV (a git worktree in a temporary folder, sharing
# this checkout's target directory so that dependencies are reused; its binary is copied aside)
# and the working tree, runs their benches alternately (f32 and bf16, the paper's pipeline: no
# refinement, 100 DDPM steps) and prints the ratios.
#   bash tools/compare.sh --against REV [SWEEP] [REPS]    e.g. bash tools/compare.sh --against 3520589 5x1 5
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
if [ "${1:-}" = "--against" ]; then
  rev="${2:?--against needs a revision}"
  sweep="${3:-5x1}"
  reps="${4:-5}"
  out=$(mktemp -d)
  git worktree add --detach -q "$out/rev" "$rev"
  trap 'git worktree remove --force "$out/rev"; rm -rf "$out"' EXIT
  target="${CARGO_TARGET_DIR:-$PWD/target}"
  (cd "$out/rev" && CARGO_TARGET_DIR="$target" cargo build --release --quiet --bin partdex-infer)
  cp "$target/release/partdex-infer" "$out/partdex-infer-rev"
  cargo build --release --quiet --bin partdex-infer
  old="$out/partdex-infer-rev"
  new="$target/release/partdex-infer"
  for round in 1 2 3; do
    for storage in f32 bf16; do
      for side in old new; do
        bin=${!side}
        # a revision without refinement runs the paper's pipeline anyway; a newer one is told to
        flags=()
        if "$bin" bench --help | grep -q -- '--refine'; then flags+=(--refine off); fi
        PARTDEX_LOG=error "$bin" bench --weights synth:paper-minilm:0 --storage $storage --sweep "$sweep" \
          ${flags[@]+"${flags[@]}"} --reps "$reps" --warmup 1 --json > "$out/$side-$storage-$round.json"
      done
    done
  done
  python3 - "$out" "$rev" <<'PY'
import json, sys, glob, statistics
d, rev = sys.argv[1], sys.argv[2]
def load(side, storage):
    rows = {}
    for f in sorted(glob.glob(f"{d}/{side}-{storage}-*.json")):
        for row in json.load(open(f))["rows"]:
            rows.setdefault((row["parts"], row["samples"]), []).append(row)
    return rows
med = lambda rows, k: statistics.median(r[k]["p50"] for r in rows)
print(f"| parts x samples | storage | {rev} ms | working tree ms | speed-up | denoise {rev} / working tree ms |")
print("|---|---|---:|---:|---:|---|")
for storage in ("f32", "bf16"):
    old, new = load("old", storage), load("new", storage)
    for key in sorted(new):
        o, n = med(old[key], "total_ms"), med(new[key], "total_ms")
        print(f"| {key[0]} x {key[1]} | {storage} | {o:.1f} | {n:.1f} | {o/n:.2f}x | "
              f"{med(old[key], 'denoise_ms'):.1f} / {med(new[key], 'denoise_ms'):.1f} |")
PY
  exit 0
fi
sweep="${1:-5x1}"
reps="${2:-5}"
py=tools/.venv/bin/python
out=$(mktemp -d)
cargo build --release --quiet --bin partdex-infer
bin=target/release/partdex-infer
for round in 1 2; do
  for storage in f32 bf16; do
    # --refine off: the baselines run the paper's pipeline, which has no refinement stage
    PARTDEX_LOG=error $bin bench --weights synth:paper-minilm:0 --storage $storage --sweep "$sweep" --refine off --reps "$reps" --warmup 1 --json > "$out/rust-$storage-$round.json"
  done
  $py tools/bench_torch.py --mode best --compile --sweep "$sweep" --reps "$reps" --json > "$out/best-$round.json"
  $py tools/bench_torch.py --mode reference --sweep "$sweep" --reps "$(( reps < 3 ? reps : 3 ))" --json > "$out/reference-$round.json"
done
$py - "$out" <<'PY'
import json, sys, glob, statistics
d = sys.argv[1]
def load(kind):
    runs = [json.load(open(f)) for f in sorted(glob.glob(f"{d}/{kind}-*.json"))]
    rows = {}
    for r in runs:
        for row in r["rows"]:
            rows.setdefault((row["parts"], row["samples"]), []).append(row)
    return rows
rust32, rust16, best, ref = load("rust-f32"), load("rust-bf16"), load("best"), load("reference")
med = lambda rows, k: statistics.median(r[k]["p50"] for r in rows)
print("| parts x samples | partdex f32 ms | partdex bf16 ms | torch best (b) ms | torch reference (a) ms | (a)/partdex f32 | (b)/partdex f32 | (b)/partdex bf16 | denoise: partdex f32 / (b) ms |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
for key in sorted(rust32):
    r32, r16, b, a = med(rust32[key], "total_ms"), med(rust16[key], "total_ms"), med(best[key], "total_ms"), med(ref[key], "total_ms")
    print(f"| {key[0]} x {key[1]} | {r32:.1f} | {r16:.1f} | {b:.1f} | {a:.1f} | {a/r32:.1f}x | {b/r32:.1f}x | {b/r16:.1f}x | {med(rust32[key], 'denoise_ms'):.1f} / {med(best[key], 'denoise_ms'):.1f} |")
PY
