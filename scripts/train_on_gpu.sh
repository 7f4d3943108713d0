#!/usr/bin/env bash
# Train and export a network on a machine with a CUDA GPU, in one command:
#
#   scripts/train_on_gpu.sh OUT_FOLDER [CONFIG]
#
# writes OUT_FOLDER/checkpoint.pt, OUT_FOLDER/NAME.onnx and OUT_FOLDER/summary.json (and the loss curve and
# validation pictures). It trains from the configuration's arrays file (training/arrays.py), so the GPU
# machine needs torch but not GDAL: where GDAL is, the file is made afresh; elsewhere it must have come
# along (training/data/arrays_NAME.npz, NAME the config file's name or "default"; gitignored: make it with
# `python -m training.arrays training/data/arrays_NAME.npz [--config CONFIG]` and carry it).
#
#   STEPS   training steps (default 12000: about 6 minutes on one H100 if it runs 40 steps/s, an estimate
#           made without one: ~620 kernels a step launched one by one and ~2 ms of sampling on the CPU, plus
#           48 validation passes of ~1.5 s; the log every 10 steps and summary.json give the measured rate)
#   DEVICE  cuda (default), or cpu to try it here
#   PYTHON  the interpreter (default: the first of .venv/bin/python, python3, python with the packages)
#   ARRAYS  another arrays file
set -euo pipefail
[[ $# == 1 || $# == 2 ]] || { echo "usage: $0 OUT_FOLDER [CONFIG]" >&2; exit 2; }
out=$(realpath -m "$1")
config=${2:+$(realpath "$2")}
arrays=$(realpath -m "${ARRAYS:-$(dirname "$0")/../training/data/arrays_$(basename "${2:-default}" .json).npz}")
cd "$(dirname "$0")/.."   # the repository root: python -m finds training/ and the core there

packages="torch numpy scipy skimage matplotlib onnx onnxscript"   # training's, and the ONNX export's
candidates=${PYTHON:-.venv/bin/python python3 python}
python=
for candidate in $candidates; do
  if command -v "$candidate" >/dev/null && "$candidate" -c "import ${packages// /, }" 2>/dev/null; then
    python=$candidate
    break
  fi
done
[[ -n $python ]] || { echo "No Python here ($candidates) has all of $packages." >&2; exit 1; }

config_args=()
if [[ -n $config ]]; then config_args=(--config "$config"); fi
if "$python" -c "import osgeo.gdal" 2>/dev/null; then
  GDAL_PAM_ENABLED=NO "$python" -m training.arrays "$arrays" "${config_args[@]}"
fi
"$python" -m training.train --arrays "$arrays" "${config_args[@]}" --device "${DEVICE:-cuda}" \
  --steps "${STEPS:-12000}" --out "$out"
