# Issue 6: expert success and demos/s of every task over 500 episodes. Resumable: a tasks.json from an
# earlier call, placed at benchmarks/gpu/tasks.json, is continued. Then, off the GPU:
#   python benchmarks/bench_tasks.py --out tasks.json --docs docs --docs-only
. benchmarks/gpu/common.sh
mkdir -p /tmp/tasks_run; [ -f benchmarks/gpu/tasks.json ] && cp benchmarks/gpu/tasks.json /tmp/tasks_run/tasks.json
# the workers' part files stay in /tmp: only the merged tasks.json goes to $OUT
timeout $((${BUDGET:-470} + 60)) python3 benchmarks/bench_tasks.py --episodes 500 --workers ${WORKERS:-10} \
  --budget-s ${BUDGET:-470} --out /tmp/tasks_run/tasks.json > "$OUT/tasks.log" 2>&1
cp /tmp/tasks_run/tasks.json "$OUT/tasks.json"
grep -v -i warp "$OUT/tasks.log" | tail -30
