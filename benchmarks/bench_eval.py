"""Closed-loop evaluation throughput: episodes/s of whole jitted episodes, at several chunk sizes.

For each chunk size N, one compiled function (mjx_instruct.eval.evaluator.TaskEvaluator) resets N
envs, then scans over the task's macro steps: render the cameras, encode them with the instruction,
run the policy over its history window, execute the macro step with IK, check success. The episode
axis is sharded over --devices devices (default all). Agents:
  policy   a freshly initialised agent of the training config (paper: M3AE-B/16 at 128 px in the loop;
           --tiny: the quickstart's); success is meaningless, the cost is what counts
  expert   the scripted expert without rendering (the simulator's own cost)
Timings: median over --repeats chunks after one warm-up chunk; compile time separately.
Issue 5's target: 500 episodes of a task in under 60 s with the B/16 encoder in the loop on one H100.

  python benchmarks/bench_eval.py --json eval.json                               # GPU defaults
  python benchmarks/bench_eval.py --tiny --sizes 4,8 --repeats 1 --task reach_target   # CPU smoke run
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time

import mjx_instruct  # noqa: F401  (sets XLA flags before jax loads)

import jax
import jax.numpy as jnp
import numpy as np

from mjx_instruct.data.tokenizer import Tokenizer
from mjx_instruct.eval import evaluator as ev
from mjx_instruct.tasks import env as env_lib
from mjx_instruct.train import config as config_lib
from mjx_instruct.train import parallel
from mjx_instruct.train.model import BCModel


def bench(args, agent_name: str, size: int, mesh) -> dict:
  config = config_lib.apply_overrides(config_lib.get_config("quickstart" if args.tiny else "paper"),
                                      [f"compute_dtype={args.dtype}"] + list(args.override))
  tokenizer = Tokenizer(length=config.encoder.text_length)
  eval_config = ev.EvalConfig(episodes=size * (args.repeats + 1), batch=size)
  if agent_name == "policy":
    model = BCModel.create(config, args.image_size)
    env = env_lib.make(args.task, image_size=args.image_size)
    agent = ev.policy_agent(model, env.config.cameras)
    params = jax.jit(model.init)(jax.random.key(0))
  else:
    env = env_lib.make(args.task, render=False)
    agent, params = ev.scripted_agent(), jnp.float32(ev.EXPERT_EPS)
  evaluator = ev.TaskEvaluator(env, agent, params, eval_config, tokenizer, mesh)
  evaluator.run_chunk(params, 0)  # warm-up
  times, success = [], []
  for chunk in range(1, args.repeats + 1):
    start = time.perf_counter()
    results, _ = evaluator.run_chunk(params, chunk)
    times.append(time.perf_counter() - start)
    success.append(results["success"])
  median = statistics.median(times)
  return {"agent": agent_name, "task": args.task, "chunk": size, "devices": mesh.devices.size,
          "config": config.name, "image_size": args.image_size if agent_name == "policy" else None,
          "dtype": args.dtype, "episodes_per_s": size / median, "median_chunk_s": median, "chunk_times_s": times,
          "compile_s": evaluator.compile_s, "max_steps": env.max_steps,
          "seconds_for_500": 500 / (size / median), "success": float(np.concatenate(success).mean())}


def main():
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("--task", default="open_drawer")
  parser.add_argument("--tiny", action="store_true", help="the quickstart's tiny encoder/policy (CPU smoke runs)")
  parser.add_argument("--agents", default="policy,expert")
  parser.add_argument("--sizes", default="64,256,512", help="episodes per compiled chunk")
  parser.add_argument("--image-size", type=int, default=None, help="default: 128, or 32 with --tiny")
  parser.add_argument("--dtype", default="float32", choices=("float32", "bfloat16"))
  parser.add_argument("--devices", type=int, help="first N devices (default: all)")
  parser.add_argument("--repeats", type=int, default=3)
  parser.add_argument("--override", action="append", default=[], metavar="KEY=VALUE")
  parser.add_argument("--json", help="write all results here")
  args = parser.parse_args()
  args.image_size = args.image_size or (32 if args.tiny else 128)
  mesh = parallel.make_mesh(args.devices)
  results = []
  for agent in args.agents.split(","):
    for size in (int(s) for s in args.sizes.split(",")):
      try:
        row = bench(args, agent, size, mesh)
      except jax.errors.JaxRuntimeError as e:  # e.g. out of device memory: record it, go on with the rest
        results.append({"agent": agent, "chunk": size, "error": str(e)[:2000]})
        print(f"{agent:7s} chunk {size:5d}: failed: {str(e).splitlines()[0][:200]}")
        continue
      results.append(row)
      print(f"{agent:7s} chunk {size:5d} on {row['devices']} device(s): {row['episodes_per_s']:8.1f} episodes/s, "
            f"500 episodes in {row['seconds_for_500']:6.1f} s, compile {row['compile_s']:.0f} s")
  if args.json:
    meta = {"backend": jax.default_backend(), "devices": [str(d) for d in mesh.devices.flat],
            "python": platform.python_version(), "jax": jax.__version__}
    with open(args.json, "w") as f:
      json.dump({"meta": meta, "results": results}, f, indent=2)
    print(f"wrote {args.json}")


if __name__ == "__main__":
  main()
