#!/usr/bin/env bash
# Training speed on CUDA: eager, TF32, compiled, compiled with CUDA graphs, bf16 (bench/gpu_check.py).
#
#   bash bench/gpu_check.sh
#   bash bench/gpu_check.sh --dry-run    # on any machine: the code path on the CPU, one iteration per variant
#
# On a GPU machine whose Python already has torch (CUDA build), lightning, torchmetrics, pandas
# and matplotlib but not the project's other dependencies, and no package registry: those are
# installed from ./wheelhouse, carried with the working tree and made here by
# `make gpu-wheelhouse` (wheels for that machine's Python, GPU_PYTHON_VERSION, default 3.12).
# PY picks the interpreter (default .venv/bin/python if there is one, else python3).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-$([[ -x .venv/bin/python ]] && echo .venv/bin/python || echo python3)}
if ! "$PY" -c "import hydra, omegaconf, roma, stochmotion" 2>/dev/null; then
  [[ -d wheelhouse ]] || { echo "error: $PY lacks hydra-core, omegaconf, roma or stochmotion, and there is no ./wheelhouse to install them from (make gpu-wheelhouse)" >&2; exit 1; }
  # setuptools >= 77 builds the project's metadata (an SPDX license); the machine's may be older.
  "$PY" -m pip install --quiet --no-index --find-links wheelhouse hydra-core omegaconf roma 'setuptools>=77'
  "$PY" -m pip install --quiet --no-index --no-deps --no-build-isolation .
fi
"$PY" -c "import torch; print('torch', torch.__version__, 'cuda', torch.version.cuda, torch.cuda.get_device_name(0) if torch.cuda.is_available() else 'no GPU')"
timeout 540 "$PY" bench/gpu_check.py "$@"
