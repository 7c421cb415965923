# Issue 5: a 4-task evaluation with B/16 in the loop, compile workers 1 vs 4, cold vs warm persistent cache;
# BC steps/s at batch 512 with cached features gathered on the host vs row indices into on-device features.
. benchmarks/gpu/common.sh
ev="python3 benchmarks/bench_eval.py --suite 4 --agents policy --sizes 250 --episodes 500 --dtype bfloat16"
timeout 300 $ev --compile-workers 1 --compile-cache /tmp/cache_w1 --json "$OUT/suite_w1.json" > "$OUT/eval.log" 2>&1
timeout 160 $ev --compile-workers 4 --compile-cache /tmp/cache_w4 --json "$OUT/suite_w4.json" >> "$OUT/eval.log" 2>&1
timeout 90 $ev --compile-workers 4 --compile-cache /tmp/cache_w4 --json "$OUT/suite_w4_warm.json" >> "$OUT/eval.log" 2>&1
grep -v -i warp "$OUT/eval.log" | tail -30
timeout 120 python3 benchmarks/bench_train.py --modes cached,cached_rows --batches 512 --json "$OUT/train.json" \
  > "$OUT/train.log" 2>&1; tail -12 "$OUT/train.log"
