#!/usr/bin/env bash
# GPU-machine driver: activates the staged packages and runs the named stages, logs and JSON into $OUT.
#   bash benchmarks/gpu_run.sh cold physics env tests kernels depth train
set -o pipefail
source .devw/rest/activate.sh || exit 1
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/xp_out}; mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
for stage in "$@"; do
  echo "=== $stage $(date -u +%H:%M:%S)"
  case "$stage" in
    cold) python benchmarks/cold_start.py --envs 4096 --out "$OUT/cold_start.json" 2>&1 | tail -5 ;;
    warm) python benchmarks/cold_start.py --envs 4096 --out "$OUT/warm_start.json" 2>&1 | tail -3 ;;
    physics) python benchmarks/physics.py --envs 1024 4096 8192 --terrain flat parkour --out "$OUT/physics.json" 2>&1 | grep -v "^Module" | tail -12 ;;
    variants)
      for v in "--contact-path newton" "--colliders feet_trunk" "--pd-mode drive" "--actions random"; do
        python benchmarks/physics.py --envs 4096 --terrain flat parkour $v 2>&1 | grep '^{' ; done | tee "$OUT/physics_variants.jsonl" ;;
    env) python benchmarks/env_step.py --envs 4096 8192 --out "$OUT/env_step.json" 2>&1 | grep -v "^Module" | tail -6 ;;
    tests) python -m pytest -q -x tests -k "cuda" -p no:cacheprovider 2>&1 | tail -25 | tee "$OUT/tests_cuda.txt" ;;
    alltests) python -m pytest -q tests -p no:cacheprovider 2>&1 | tail -30 | tee "$OUT/tests_all.txt" ;;
    kernels) python benchmarks/kernels.py --device cuda:0 --out "$OUT/kernels.json" 2>&1 | tail -12 ;;
    depth) python benchmarks/depth.py --device cuda:0 --out "$OUT/depth.json" 2>&1 | tail -12 ;;
    train) python -m xp_engine.train --max-iterations ${TRAIN_ITERS:-30} --log-dir "$OUT/logs" --run-name gpu --no-export 2>&1 | grep -E "xp_engine|Mean reward|terrain_level|steps/s|Iteration time|Computation|Total" | tail -40 ;;
    *) echo "unknown stage $stage" ;;
  esac
done
echo "=== done $(date -u +%H:%M:%S)"
