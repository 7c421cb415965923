# Issue 5: does an XLA flag cut a task's compile on the GPU, and at what cost in run time? One task
# (open_drawer, B/16 policy in the loop, bf16, chunks of 250), each setting of SETS ('|'-separated
# XLA_FLAGS; an empty one is XLA's defaults) in a fresh process with no persistent cache; then, if
# TASKS_UNTIL is set, issue 6's task table. Measured on 2026-12-24: the
# defaults, --xla_llvm_disable_expensive_passes=true and --xla_gpu_autotune_level=0 (RESULTS.md).
# XLA compiles a GPU program's LLVM module on one thread unless told otherwise, hence the default SETS.
. benchmarks/gpu/common.sh
PARALLEL="--xla_gpu_enable_llvm_module_compilation_parallelism=true --xla_gpu_force_compilation_parallelism=16"
SETS=${SETS:-"|$PARALLEL"}
# Each policy row gives the task's env-program compile and the policy's act compile apart; AGENTS=policy,rendered
# also runs the expert in the same rendered envs without the policy: the policy's share of the run.
ev="python3 benchmarks/bench_eval.py --task open_drawer --agents ${AGENTS:-policy} --sizes 250 --repeats 2 --dtype bfloat16"
sets=(); [ "$SETS" != none ] && IFS='|' read -ra sets <<< "$SETS"  # SETS=none: the suite and tasks only
for flags in "${sets[@]}"; do
  name=$(echo "default$flags" | tr -c 'a-z0-9\n' _ | cut -c1-80)
  echo "== XLA_FLAGS='$flags'" >> "$OUT/flags.log"
  XLA_FLAGS="$flags" timeout ${FLAGS_S:-170} $ev --json "$OUT/flags_$name.json" >> "$OUT/flags.log" 2>&1
done
[ -f "$OUT/flags.log" ] && grep -v -i warp "$OUT/flags.log" | tail -12
# The suite in threads (what `mjx-instruct eval` does), with SUITE_FLAGS (default: the parallel LLVM
# compile), cold and then warm persistent cache.
if [ -n "$SUITE" ]; then
  sv="python3 benchmarks/bench_eval.py --suite $SUITE --compile-workers ${THREADS:-8} --agents policy --sizes 250 \
    --episodes 500 --dtype bfloat16 --compile-cache /tmp/cache_threads"
  XLA_FLAGS="${SUITE_FLAGS-$PARALLEL}" timeout ${COLD_S:-300} $sv --json "$OUT/suite_threads_cold.json" > "$OUT/suite.log" 2>&1
  XLA_FLAGS="${SUITE_FLAGS-$PARALLEL}" timeout ${WARM_S:-120} $sv --json "$OUT/suite_threads_warm.json" >> "$OUT/suite.log" 2>&1
  grep -v -i warp "$OUT/suite.log" | tail -6
fi
# TASKS_UNTIL=S: issue 6's task table continues until S seconds after this script started (a call's
# limit, less the minute tasks.sh needs to stop its workers and merge).
if [ -n "$TASKS_UNTIL" ]; then
  BUDGET=$((TASKS_UNTIL - SECONDS - 60)) WORKERS=${WORKERS:-12} bash benchmarks/gpu/tasks.sh
fi
