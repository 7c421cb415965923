# Issues 2 and 4: physics / macro steps / images per second at 8,192 envs; pick_and_lift demos/s.
. benchmarks/gpu/common.sh
timeout ${SIM_S:-300} python3 benchmarks/bench_sim.py --task pick_and_lift --batch 8192 --size 64 128 --repeats 3 \
  --out "$OUT/sim.jsonl" > "$OUT/sim.log" 2>&1; tail -15 "$OUT/sim.log"
timeout ${DEMOS_S:-260} python3 benchmarks/bench_demos.py --tasks pick_and_lift --batch 1024 --repeats 2 --size 128 \
  --out "$OUT/demos.json" > "$OUT/demos.log" 2>&1; tail -15 "$OUT/demos.log"
