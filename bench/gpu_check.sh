#!/usr/bin/env bash
# One GPU check, from a fresh copy of the repository on a machine with a CUDA GPU and no
# network: install what is missing from a wheels folder, run the `gpu` tests, then measure,
# at the paper's settings (U-Net width 32, batch 256, 1024 samples):
#   - ablate data on the GPU: the solver's specifications per second (one shard of 128);
#   - the training step: fp32 and bf16, eager and compiled (trainer.compile=true);
#   - sampling 1024 trajectories at 100 and 10 Euler steps, fp32 and bf16;
#   - STL exact robustness throughput at 8k-64k trajectories;
# and print one table. Every step has a timeout and the whole run stays within 8 minutes of
# wall time; a step that fails prints FAILED and the script goes on.
#
#     bash bench/gpu_check.sh [WHEELS_DIR]      # default: ./wheels (or $WHEELS)
#
# The machine is expected to have Python 3.12 with PyTorch (CUDA build), Lightning, PyG,
# transformers, h5py, matplotlib, pytest and hypothesis installed; omegaconf (needed), wandb
# and rtamt (optional) come from WHEELS_DIR. Fill that folder on any machine with network
# (a CPU one is fine: only binary wheels for the GPU machine's platform are fetched):
#
#     pip download --only-binary=:all: --python-version 3.12 --platform manylinux2014_x86_64 \
#         -d wheels omegaconf==2.4.0 wandb==0.31.0 setuptools
#     pip download --only-binary=:all: --python-version 3.12 --platform manylinux2014_x86_64 \
#         -d wheels rtamt==0.4.10 antlr4-python3-runtime==4.7     # optional: the rtamt baseline
#
# A package published as source only (antlr4-python3-runtime, which rtamt needs, may be one)
# is refused by --only-binary; build its wheel there instead, e.g.
# `pip wheel --no-deps -w wheels antlr4-python3-runtime==4.7` (pure Python: any platform).
# Put `wheels/` in the repository copy (git does not track it) or pass its path. docs/gpu.md
# has the details.
#
# Environment: OUT (where results go; default a new temporary folder), DEVICE (default cuda;
# DEVICE=cpu TINY=1 checks the script's commands on a CPU machine with tiny sizes), INSTALL
# (default 1; 0 installs nothing and uses the repository through PYTHONPATH), PYTHON.
set -u
cd "$(dirname "$0")/.."
REPO=$(pwd)
WHEELS=${1:-${WHEELS:-wheels}}
DEVICE=${DEVICE:-cuda}
INSTALL=${INSTALL:-1}
TINY=${TINY:-0}
BUDGET=${BUDGET:-470}  # seconds for everything (8 minutes, less a margin for the table)
RESULTS=${OUT:-$(mktemp -d)}/gpu_check
WORK=$(mktemp -d)
mkdir -p "$RESULTS"
PY=${PYTHON:-python3}
export ABLATE_HOME="$WORK/home" MPLBACKEND=Agg WANDB_MODE=disabled PYTHONPATH="$REPO${PYTHONPATH:+:$PYTHONPATH}"
START=$SECONDS
: > "$RESULTS/steps.txt"

left() { echo $((BUDGET - (SECONDS - START))); }

# step NAME TIMEOUT COMMAND...: run COMMAND with at most TIMEOUT seconds (less if the budget
# is nearly spent), its output in $RESULTS/NAME.log (the last lines shown); never stops the script.
step() {
  local name=$1 limit=$2 t0=$SECONDS rc status
  shift 2
  local remaining
  remaining=$(left)
  if [ "$remaining" -lt 15 ]; then
    echo "== $name: SKIPPED (the 8-minute budget is spent)"
    echo "$name|SKIPPED|0" >> "$RESULTS/steps.txt"
    return 0
  fi
  [ "$limit" -gt $((remaining - 12)) ] && limit=$((remaining - 12))  # 10 s more to kill it
  echo "== $name (timeout ${limit}s): $*"
  timeout -k 10 "$limit" "$@" > "$RESULTS/$name.log" 2>&1
  rc=$?
  if [ $rc -eq 0 ]; then status=ok; elif [ $rc -eq 124 ] || [ $rc -eq 137 ]; then status="FAILED (timeout ${limit}s)"; else status="FAILED (exit $rc)"; fi
  tail -n 15 "$RESULTS/$name.log" | sed 's/^/   /'
  echo "   -> $status, $((SECONDS - t0)) s"
  echo "$name|$status|$((SECONDS - t0))" >> "$RESULTS/steps.txt"
  return 0
}

# ------------------------------------------------------------------ setup (no network)
setup() {
  if [ "$INSTALL" != 1 ]; then
    echo "INSTALL=$INSTALL: nothing installed"
    "$PY" -c "import torch, omegaconf, ablate; print('torch', torch.__version__)"
    return
  fi
  # a system Python: a venv that sees its packages (pip may refuse to write there); a venv
  # or conda Python: install into it
  if "$PY" -c 'import sys; sys.exit(sys.prefix != sys.base_prefix)' 2>/dev/null \
      && "$PY" -m venv --system-site-packages "$WORK/venv"; then
    PY="$WORK/venv/bin/python"
  fi
  echo "python: $PY"
  local need="" optional="" pkg
  "$PY" -c "import omegaconf" 2>/dev/null || need="omegaconf==2.4.0"
  for pkg in wandb rtamt; do "$PY" -c "import $pkg" 2>/dev/null || optional="$optional $pkg"; done
  if [ -n "$need" ]; then
    [ -d "$WHEELS" ] || echo "no wheels folder $WHEELS (see the top of this script)"
    timeout 40 "$PY" -m pip install --no-index --find-links "$WHEELS" $need || return 1
  fi
  for pkg in $optional; do  # optional: the gpu tests and measurements run without them
    timeout 40 "$PY" -m pip install --no-index --find-links "$WHEELS" "$pkg" >/dev/null 2>&1 \
      && echo "installed $pkg" || echo "$pkg: not installed (no wheel in $WHEELS); not needed here"
  done
  "$PY" -c "import setuptools" 2>/dev/null \
    || timeout 30 "$PY" -m pip install --no-index --find-links "$WHEELS" setuptools
  # the project itself, without touching the preinstalled torch; PYTHONPATH covers a failure
  timeout 40 "$PY" -m pip install --no-deps --no-build-isolation --no-index -e . \
    || echo "pip install -e . failed: the repository is used through PYTHONPATH"
  "$PY" -c "import torch, omegaconf, ablate; print('torch', torch.__version__, 'cuda', torch.version.cuda, \
'available', torch.cuda.is_available(), torch.cuda.get_device_name() if torch.cuda.is_available() else '')"
}

echo "gpu_check: results in $RESULTS, device $DEVICE, budget ${BUDGET}s"
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
t0=$SECONDS
if setup > "$RESULTS/setup.log" 2>&1; then status=ok; else status=FAILED; fi
tail -n 8 "$RESULTS/setup.log" | sed 's/^/   /'
echo "setup|$status|$((SECONDS - t0))" >> "$RESULTS/steps.txt"
echo "== setup: $status"
[ -x "$WORK/venv/bin/python" ] && PY="$WORK/venv/bin/python"

# ------------------------------------------------------------------ sizes
if [ "$TINY" = 1 ]; then  # only to check the commands: seconds on a CPU
  TESTS="tests/test_gpu.py"; DATA_SPECS=4; TRAIN_SPECS=12; TRAIN_SHARD=4; TRAIN_WORKERS=1; TRAIN_ITERS=5
  STEPS=1; REPEATS=1; SIZES="256 512"; FORMULAS=4; SAMPLE_STEPS="2 1"
else
  TESTS="tests"; DATA_SPECS=128; TRAIN_SPECS=384; TRAIN_SHARD=24; TRAIN_WORKERS=12; TRAIN_ITERS=40
  STEPS=20; REPEATS=3; SIZES="8192 16384 32768 65536"; FORMULAS=256; SAMPLE_STEPS="100 10"
fi
TRAIN_DATA="$WORK/train-data"

# ------------------------------------------------------------------ tests and measurements
step pytest_gpu 110 "$PY" -m pytest -m gpu -q -p no:cacheprovider --continue-on-collection-errors $TESTS
# the solver on the device: one shard of DATA_SPECS specifications, default solver settings
step data_solver 60 "$PY" bench/bench_data.py --device "$DEVICE" --envs linear --specs $DATA_SPECS \
  --shard-size $DATA_SPECS --workers 1 --repeats 1 --baseline-specs 0 --json "$RESULTS/data.json"
# demonstrations to train and sample from (their quality does not matter here): on the CPU cores
step train_data 35 "$PY" -m ablate data env=linear n_specs=$TRAIN_SPECS shard_size=$TRAIN_SHARD \
  workers=$TRAIN_WORKERS device=cpu solver.iterations=$TRAIN_ITERS out="$TRAIN_DATA"
TRAIN=(bench/bench_train.py --device "$DEVICE" --data "$TRAIN_DATA" --encoders gcn --steps $STEPS --repeats $REPEATS)
step train_eager 45 "$PY" "${TRAIN[@]}" --no-sampling --variants plain bf16 --json "$RESULTS/train_eager.json"
step train_compiled_fp32 65 "$PY" "${TRAIN[@]}" --no-sampling --variants compiled_fp32 --json "$RESULTS/train_compiled_fp32.json"
step train_compiled_bf16 65 "$PY" "${TRAIN[@]}" --no-sampling --variants compiled --json "$RESULTS/train_compiled_bf16.json"
step sampling 45 "$PY" "${TRAIN[@]}" --sampling-only --sampling-steps $SAMPLE_STEPS --sampling-variants plain bf16 \
  --json "$RESULTS/sampling.json"
step stl 30 "$PY" bench/bench_stl.py --device "$DEVICE" --repeats $REPEATS --sizes $SIZES --no-rtamt \
  --many-formulas $FORMULAS --json "$RESULTS/stl.json"

# ------------------------------------------------------------------ one table
"$PY" - "$RESULTS" <<'EOF'
import json, sys
from pathlib import Path

results = Path(sys.argv[1])
print("\n| step | status | seconds |\n|---|---|---|")
for line in (results / "steps.txt").read_text().splitlines():
    name, status, seconds = line.split("|")
    print(f"| {name} | {status} | {seconds} |")
print("\n| measurement | value | unit |\n|---|---|---|")
names = ["data", "train_eager", "train_compiled_fp32", "train_compiled_bf16", "sampling", "stl"]
for name in names:
    path = results / f"{name}.json"
    rows = json.loads(path.read_text()) if path.exists() else []
    if not rows:
        print(f"| {name} | FAILED (no measurement) | |")
    for row in rows:
        value = row["value"]
        shown = f"{value:,.0f}" if value >= 100 else f"{value:.4g}"
        print(f"| {row['measurement']} | {shown} | {row['unit']} |")
EOF
echo "gpu_check: $((SECONDS - START)) s; logs and JSON in $RESULTS"
