#!/usr/bin/env bash
# GPU benchmark driver: runs the named stages on any CUDA machine where xp_engine is installed, and writes each
# stage's JSON and log into $OUT (it runs from the repository root, wherever it is called from):
#
#   pip install -e ".[dev]"                       # or any environment where `python3 -c "import xp_engine"` works
#   OUT=/tmp/xp_out bash benchmarks/gpu_run.sh physics env kernels depth tests train
#   bash benchmarks/gpu_run.sh parkour_probes:240 envp:100     # stage:limit, a time limit in seconds (default 600)
#
# Set up the Python environment before calling it; the script activates nothing. Optional variables:
#   PY=python3                           the interpreter to run the stages with
#   OUT=/tmp/xp_out                      where JSON and logs go
#   XP_ENGINE_WARP_CACHE_TARBALL=FILE    a prebuilt Warp kernel cache (.tar.xz, tools/prebuild_cuda_cache.py or
#                                        the `cachepack` stage) to extract into $WARP_CACHE_PATH first; CUBIN
#                                        loading is then forced (XP_ENGINE_WARP_CUDA_OUTPUT=cubin)
#   TRAIN_ITERS, TRAIN_ARGS, KNOBS, VARIANT_TERRAIN   stage options, see the stages below
#   TEACHER=<model_*.pt>                 the teacher the `student` stage distils and `eval_student` compares against
#                                        (default: the newest checkpoint the `teacher` stage wrote, else the shipped teacher)
#   EVAL_TEACHER=0, EVAL_DEPLOY=1        `eval_student` without the teacher's row, with the deployed teacher's row
#   STUDENT_ENVS, STUDENT_STEPS          the student's env count (default 2048) and window (default 120 steps)
#   XP_ENGINE_COMMIT=<sha>               the commit the `pack` stage records (a copied tree has no .git)
# `python benchmarks/summarize.py $OUT/*.json` prints the physics and env tables; benchmarks/RESULTS.md has the
# figures measured with these stages.
set -o pipefail
export PYTHONUNBUFFERED=1 XP_ENGINE_BUILD_LOG=${XP_ENGINE_BUILD_LOG:-1}
PY=${PY:-python3}
OUT=${OUT:-/tmp/xp_out}; mkdir -p "$OUT" && OUT=$(cd "$OUT" && pwd) || exit 1
if [ -n "${XP_ENGINE_WARP_CACHE_TARBALL:-}" ]; then
  export WARP_CACHE_PATH=${WARP_CACHE_PATH:-$HOME/.cache/warp}; mkdir -p "$WARP_CACHE_PATH"
  tar -xJf "$XP_ENGINE_WARP_CACHE_TARBALL" -C "$WARP_CACHE_PATH" || exit 1
  export XP_ENGINE_WARP_CUDA_OUTPUT=cubin
  echo "prebuilt Warp kernel cache $XP_ENGINE_WARP_CACHE_TARBALL extracted into $WARP_CACHE_PATH"
fi
cd "$(dirname "$0")/.." || exit 1  # the stages name repository paths
$PY -c "import warp, newton, torch, xp_engine; print('warp', warp.__version__, 'newton', newton.__version__, \
'torch', torch.__version__, 'cuda', torch.cuda.is_available())" || { echo "xp_engine is not importable with $PY"; exit 1; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
# each stage may carry a time limit in seconds: physics:120
# the teacher the student stages use: $TEACHER, else the newest checkpoint of the `teacher` stage's run (looked
# for before each stage), else the package's shipped teacher
TEACHER_GIVEN=${TEACHER:-}
for spec in "$@"; do
  if [ -z "$TEACHER_GIVEN" ]; then
    TEACHER=$(ls -t "${RUNS:-/tmp/xp_runs}"/teacher/model_*.pt 2>/dev/null | head -1)
    [ -z "$TEACHER" ] && [ -f xp_engine/pretrained/teacher/model.pt ] && TEACHER=pretrained
  fi
  stage=${spec%%:*}; limit=${spec#*:}; [ "$limit" = "$spec" ] && limit=600
  echo "=== $stage (limit ${limit}s) $(date -u +%H:%M:%S)"
  T="timeout -k 5 $limit"
  case "$stage" in
    cold) $T $PY benchmarks/cold_start.py --num-envs 4096 --out "$OUT/cold_start.json" 2>&1 | grep -v "Warning\|CollisionPipeline(" ;;
    warm) $T $PY benchmarks/cold_start.py --num-envs 4096 --out "$OUT/warm_start.json" 2>&1 | tail -3 ;;
    physics) $T $PY benchmarks/physics.py --num-envs 1024 4096 8192 --terrain flat parkour --out "$OUT/physics.json" 2>&1 | grep -v "^Module" | tail -12 ;;
    physics4k) $T $PY benchmarks/physics.py --num-envs 4096 --terrain flat parkour --out "$OUT/physics_4096.json" 2>&1 | grep '^{\|^\[' ;;
    parkour4k) $T $PY benchmarks/physics.py --num-envs 4096 --terrain parkour --out "$OUT/physics_parkour_4096.json" 2>&1 | grep '^{\|^\[' ;;
    parkour_knobs)  # one contact knob at a time, 4096 envs on the parkour map, fallen robots reset (limit per variant)
      for v in "" "--contact-path probes" "--contact-path probes --sim-arg collide_every_substeps=2 --sim-arg contact_gap_m=0.01" \
               "--contact-path mujoco --sim-arg terrain_walls=false" "--colliders feet_trunk" "--sim-arg collide_every_substeps=2 --sim-arg contact_gap_m=0.01" \
               "--collision-arg reduce_contacts=false" "--collision-arg max_triangle_pairs=1000000" "--sim-arg cylinders_as_capsules=false"; do
        [ -n "${KNOBS:-}" ] && [ "$((k=${k:-0}+1))" -gt "$KNOBS" ] && break  # KNOBS=3: the first three only
        $T $PY benchmarks/physics.py --num-envs 4096 --terrain parkour --steps 100 $v 2>&1 | grep '^{' ; done | tee "$OUT/physics_parkour_knobs.jsonl" ;;
    parkour_probes) $T $PY benchmarks/physics.py --num-envs 4096 --terrain parkour --steps 100 --contact-path probes --out "$OUT/physics_parkour_probes.json" 2>&1 | grep '^{' ;;
    parkour_newton) $T $PY benchmarks/physics.py --num-envs 4096 --terrain parkour --steps 100 --contact-path newton --out "$OUT/physics_parkour_newton.json" 2>&1 | grep '^{' ;;
    probes_kernel) $T $PY benchmarks/probe_contacts.py --device cuda:0 --num-envs 4096 --out "$OUT/probe_contacts.json" 2>&1 | grep '^{\|fail' ;;
    probes_every2) $T $PY benchmarks/physics.py --num-envs 4096 --terrain parkour --steps 100 --contact-path probes --sim-arg collide_every_substeps=2 --sim-arg contact_gap_m=0.01 --out "$OUT/physics_probes_every2.json" 2>&1 | grep '^{' ;;
    probes_sizes) $T $PY benchmarks/physics.py --num-envs 1024 8192 --terrain parkour --contact-path probes --out "$OUT/physics_probes_1024_8192.json" 2>&1 | grep '^{' ;;
    falls) $T $PY benchmarks/falls_by_terrain.py --num-envs 4096 --paths newton probes --out "$OUT/falls_by_terrain.json" 2>&1 | grep '^{' ;;
    cachepack)  # the Warp kernel cache this machine compiled, to carry to the next fresh machine
      $T tar -C "${WARP_CACHE_PATH:-$HOME/.cache/warp}" -cf - . | xz -T0 -3 > "$OUT/warp_cache_gpu.tar.xz"; ls -la "$OUT/warp_cache_gpu.tar.xz" ;;
    physics_more) $T $PY benchmarks/physics.py --num-envs 1024 8192 --terrain flat parkour --out "$OUT/physics_1024_8192.json" 2>&1 | grep '^{' ;;
    mujoco) $T $PY benchmarks/physics.py --num-envs 4096 --terrain parkour flat --contact-path mujoco --sim-arg terrain_walls=false --out "$OUT/physics_mujoco.json" 2>&1 | grep '^{' ;;
    variants)
      for v in "--contact-path mujoco --sim-arg terrain_walls=false" "--colliders feet_trunk" "--pd-mode drive"; do
        $T $PY benchmarks/physics.py --num-envs 4096 --terrain ${VARIANT_TERRAIN:-parkour flat} --steps 100 $v 2>&1 | grep '^{' ; done | tee "$OUT/physics_variants.jsonl" ;;
    env8k) $T $PY benchmarks/env_step.py --num-envs 8192 --eager-envs --out "$OUT/env_step_8192.json" 2>&1 | grep '^{' ;;
    envg) $T $PY benchmarks/env_step.py --num-envs 4096 --eager-envs --contact-path newton --out "$OUT/env_step_graph.json" 2>&1 | grep '^{' ;;
    envp) $T $PY benchmarks/env_step.py --num-envs 4096 --eager-envs --contact-path probes --out "$OUT/env_step_probes.json" 2>&1 | grep '^{' ;;
    env) $T $PY benchmarks/env_step.py --num-envs 4096 --eager-envs 4096 --out "$OUT/env_step.json" 2>&1 | grep '^{\|^\[' ;;
    tests) $T $PY -m pytest -q tests -k "cuda" -p no:cacheprovider 2>&1 | tail -25 | tee "$OUT/tests_cuda.txt" ;;
    tests_new) $T $PY -m pytest -q tests -k "cuda and (graph_step_matches or no_sync or hfield or probe or box_top or sharp_step)" -p no:cacheprovider 2>&1 | tail -25 | tee "$OUT/tests_cuda_new.txt" ;;
    tests_student) $T $PY -m pytest -q tests/test_student_cuda.py -p no:cacheprovider 2>&1 | tail -25 | tee "$OUT/tests_student_cuda.txt" ;;
    alltests) $T $PY -m pytest -q tests -p no:cacheprovider 2>&1 | tail -30 | tee "$OUT/tests_all.txt" ;;
    kernels) $T $PY benchmarks/kernels.py --device cuda:0 --out "$OUT/kernels.json" 2>&1 | tail -12 ;;
    depth) $T $PY benchmarks/depth.py --device cuda:0 --out "$OUT/depth.json" 2>&1 | tail -12 ;;
    teacher)  # one piece of the from-scratch teacher run: starts it, or resumes its newest checkpoint (RUNS, MINUTES)
      RUNS=${RUNS:-/tmp/xp_runs}; last=$(ls -t "$RUNS"/teacher/model_*.pt 2>/dev/null | head -1)
      if [ -n "$last" ]; then a=(--resume "$last"); else a=(--log-dir "$RUNS" --run-name teacher); fi
      $T $PY -m xp_engine.train --task parkour_teacher --num-envs ${TEACHER_ENVS:-4096} --max-minutes ${MINUTES:-8} \
        "${a[@]}" ${TRAIN_ARGS:-} 2>&1 | grep -vE "^\s*$|Warning|CollisionPipeline" | grep -E "xp_engine|Learning iteration|Mean reward|terrain_level|goals_reached|fell_frac|diverged|overflow|unconverged|Collection|Iteration time|Traceback|Error|error" | tail -60 | tee -a "$OUT/teacher_log.txt"
      d="$RUNS/teacher"; cp "$d"/curve.png "$d"/curve.json "$d"/config.json "$OUT"/ 2>/dev/null
      cp "$(ls -t "$d"/model_*.pt | head -1)" "$OUT"/ 2>/dev/null
      [ -d "$d/exported" ] && tar -C "$d" -cf "$OUT/exported.tar" exported ;;
    eval_teacher)  # the teacher as trained (privileged encoder) vs deployable (history encoder + estimator)
      RUNS=${RUNS:-/tmp/xp_runs}; last=$(ls -t "$RUNS"/teacher/model_*.pt | head -1)
      $T $PY -m xp_engine.evaluate --compare "privileged=$last@privileged" "deployable=$last@deploy" \
        --num-envs ${EVAL_ENVS:-256} --seconds ${EVAL_SECONDS:-30} --out "$OUT/eval_teacher" --quiet 2>&1 | tail -40 ;;
    student)  # one piece of the depth-student distillation: starts it from $TEACHER, or resumes its newest checkpoint
      RUNS=${RUNS:-/tmp/xp_runs}; last=$(ls -t "$RUNS"/student/model_*.pt 2>/dev/null | head -1)
      if [ -n "$last" ]; then a=(--resume "$last"); else a=(--teacher "${TEACHER:-pretrained}" --log-dir "$RUNS" --run-name student ${STUDENT_STEPS:+--num-steps-per-env $STUDENT_STEPS}); fi
      $T $PY -m xp_engine.train --student --task parkour_student --num-envs ${STUDENT_ENVS:-2048} --heading ${HEADING:-mts} \
        --max-minutes ${MINUTES:-8} "${a[@]}" ${TRAIN_ARGS:-} 2>&1 | grep -vE "^\s*$|Warning|CollisionPipeline|Episode_Reward" | grep -E "xp_engine|Learning iteration|terrain_level|goals_reached|fell_frac|diverged|overflow|unconverged|loss|heading|Iteration time|Traceback|Error|error" | tail -60 | tee -a "$OUT/student_log.txt"
      d="$RUNS/student"; cp "$d"/curve.png "$OUT"/student_curve.png 2>/dev/null; cp "$d"/curve.json "$OUT"/student_curve.json 2>/dev/null
      cp "$(ls -t "$d"/model_*.pt | head -1)" "$OUT"/ 2>/dev/null
      # the export is about 73 MB (the backbone's 62400 x 128 layer, twice): pieces of 15 MB, each under $OUT's
      # 16 MiB file limit; cat student_exported.tar.part_* > student_exported.tar puts it back together
      [ -d "$d/exported" ] && tar -C "$d" -cf - exported | split -b 15M - "$OUT/student_exported.tar.part_" ;;
    eval_student)  # the student's export against the teacher as trained (EVAL_DEPLOY=1: and deployed; EVAL_TEACHER=0:
      # the student alone, to set beside an earlier teacher evaluation of the same seed), same courses
      RUNS=${RUNS:-/tmp/xp_runs}; rows=()
      if [ "${EVAL_TEACHER:-1}" != 0 ] || [ -n "${EVAL_DEPLOY:-}" ]; then TEACHER=${TEACHER:-pretrained:teacher}; fi
      [ "${EVAL_TEACHER:-1}" != 0 ] && rows+=("privileged=$TEACHER@privileged")
      [ -n "${EVAL_DEPLOY:-}" ] && rows+=("deployable=$TEACHER@deploy")
      $T $PY -m xp_engine.evaluate --compare "${rows[@]}" "student=$RUNS/student/exported/policy.pt" \
        --num-envs ${EVAL_ENVS:-256} --seconds ${EVAL_SECONDS:-30} --out "$OUT/eval_student" --quiet 2>&1 | tail -40 ;;
    pack)  # the newest teacher checkpoint (and the student's export, when there is one) as the package's shipped
      # policies (xp_engine/pretrained/ layout), with their evaluations, into $OUT/pretrained.tar.part_* (15 MB pieces: cat them > pretrained.tar)
      RUNS=${RUNS:-/tmp/xp_runs}; last=$(ls -t "$RUNS"/teacher/model_*.pt | head -1); a=(--teacher "$last")
      [ -f "$OUT/eval_teacher/eval.json" ] && a+=(--teacher-eval "$OUT/eval_teacher/eval.json")
      [ -d "$RUNS/student/exported" ] && a+=(--student "$RUNS/student/exported")
      [ -f "$OUT/eval_student/eval.json" ] && a+=(--student-eval "$OUT/eval_student/eval.json")
      $T $PY -m xp_engine.pretrained.pack "${a[@]}" --out "$OUT/pretrained" --record \
        gpu="$(nvidia-smi --query-gpu=name --format=csv,noheader | head -1)" date="$(date -u +%F)" \
        commit="${XP_ENGINE_COMMIT:-unknown}" 2>&1 | tail -3
      tar -C "$OUT" -cf - pretrained | split -b 15M - "$OUT/pretrained.tar.part_" && rm -rf "$OUT/pretrained" ;;
    distill) $T $PY benchmarks/distill.py --device cuda:0 --num-envs ${STUDENT_ENVS:-2048} --steps 120 --iterations 5 \
      --out "$OUT/distill.json" 2>&1 | grep '^{' ;;
    scaling) $T $PY benchmarks/scaling.py --gpus ${SCALING_GPUS:-1 2 4} --num-envs 4096 --out "$OUT/scaling.json" 2>&1 | grep '^{' ;;
    trainbench) $T $PY benchmarks/train.py --device cuda:0 --num-envs 4096 --iterations ${BENCH_ITERS:-20} --warmup 5 \
      --variants ${BENCH_VARIANTS:-base eager two_pass bf16 compile} --out "$OUT/train_bench.json" 2>&1 | grep '^{' ;;
    train) $T $PY -m xp_engine.train --max-iterations ${TRAIN_ITERS:-30} --log-dir "$OUT/logs" --run-name gpu --no-export ${TRAIN_ARGS:-} 2>&1 | grep -E "xp_engine|Mean reward|terrain_level|steps/s|Iteration time|Computation|Total" | tail -40 ;;
    *) echo "unknown stage $stage" ;;
  esac
done
echo "=== done $(date -u +%H:%M:%S)"
