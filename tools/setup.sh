#!/usr/bin/env bash
# Creates tools/.venv with the pinned Python tooling (PyTorch reference, exporters, generators).
# Usage: bash tools/setup.sh        (idempotent; re-running only installs what is missing)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
py="${PYTHON:-python3}"
if [ ! -x "$here/.venv/bin/python" ]; then
  "$py" -m venv "$here/.venv"
fi
"$here/.venv/bin/python" -m pip install --quiet --upgrade pip
"$here/.venv/bin/python" -m pip install --quiet -r "$here/requirements.txt" -c "$here/constraints.txt"
# partdex_ref and partdex_tools, editable (tools/pyproject.toml), with the venv's own setuptools:
# no build environment to fetch; re-running re-links the same checkout.
"$here/.venv/bin/python" -m pip install --quiet "setuptools>=77"
"$here/.venv/bin/python" -m pip install --quiet --no-build-isolation -e "$here"
"$here/.venv/bin/python" - <<'PY'
import torch, numpy, safetensors
import partdex_ref.model, partdex_tools.train.cli  # the editable install
print(f"tools/.venv ready: torch {torch.__version__}, numpy {numpy.__version__}, safetensors {safetensors.__version__}")
PY
