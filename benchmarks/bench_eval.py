"""Closed-loop evaluation throughput: episodes/s of whole jitted episodes, at several chunk sizes.

For each chunk size N, mjx_instruct.eval.evaluator.TaskEvaluator compiles the task's env programs
(reset N envs; one macro step: IK, physics, success check, cameras rendered) and the agent's act
(encode the cameras with the instruction, run the policy over its history window), then loops over
the task's macro steps. Compile times: env and act separately (in a suite, the act compiles once). The episode
axis is sharded over --devices devices (default all). Agents:
  policy   a freshly initialised agent of the training config (paper: M3AE-B/16 at 128 px in the loop;
           --tiny: the quickstart's); success is meaningless, the cost is what counts
  expert   the scripted expert without rendering (the simulator's own cost)
  rendered the scripted expert in the policy's envs, cameras rendered at --image-size, the policy not
           called (its run time against the policy's: the encoder's and policy's share of a run)
Timings: median over --repeats chunks after one warm-up chunk; compile time separately.
Issue 5's target: 500 episodes of a task in under 60 s with the B/16 encoder in the loop on one H100,
so that 74 tasks x 500 episodes take under 30 minutes. --suite times that loop itself (what
`mjx-instruct eval` runs over many tasks), compiles included: --compile-workers tasks compile while
earlier ones run, and --compile-cache DIR starts from a cold persistent cache (run it again with the
same DIR to time a warm one: any later evaluation of a checkpoint of the same config). --workers N
instead splits the tasks round-robin over N processes of this script that share the device, each
compiling one task at a time (on one H200 with B/16 in the loop this was slower than threads in one
process: benchmarks/RESULTS.md).

  python benchmarks/bench_eval.py --json eval.json                               # GPU defaults
  python benchmarks/bench_eval.py --tiny --sizes 4,8 --repeats 1 --task reach_target   # CPU smoke run
  python benchmarks/bench_eval.py --suite 16 --compile-workers 8 --sizes 250 --agents policy --json suite.json
  python benchmarks/bench_eval.py --suite 24 --workers 12 --sizes 250 --agents policy --json suite.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time

import mjx_instruct  # noqa: F401  (sets XLA flags before jax loads)

import jax
import numpy as np

from mjx_instruct import processes
from mjx_instruct.eval import evaluator as ev
from mjx_instruct.eval import runner
from mjx_instruct.tasks import env as env_lib
from mjx_instruct.tasks import registry
from mjx_instruct.train import config as config_lib
from mjx_instruct.train import parallel
from mjx_instruct.train.model import BCModel

import bench_meta  # beside this script


RENDERING_AGENTS = ("policy", "rendered")
AGENT_NAMES = (*RENDERING_AGENTS, "expert", "random")  # the last two: runner.reference_specs()


def agent_spec(args, agent_name: str) -> tuple[runner.AgentSpec, str]:
  """(the agent as `mjx-instruct eval` takes it, its training config's name)."""
  config = config_lib.apply_overrides(config_lib.get_config("quickstart" if args.tiny else "paper"),
                                      [f"compute_dtype={args.dtype}"] + list(args.override))
  if agent_name not in RENDERING_AGENTS:
    return runner.reference_specs()[agent_name], config.name
  model = BCModel.create(config, args.image_size)
  cameras = env_lib.EnvConfig().cameras
  policy = runner.AgentSpec(ev.policy_agent(model, cameras), jax.jit(model.init)(jax.random.key(0)), args.image_size,
                            cameras, config.encoder.text_length)
  if agent_name == "rendered":  # the expert in the policy's envs: they render, the policy is not called
    return dataclasses.replace(policy, expert_noise=ev.EXPERT_NOISE), config.name
  return policy, config.name


def bench(args, agent_name: str, size: int, mesh) -> dict:
  spec, config_name = agent_spec(args, agent_name)
  eval_config = ev.EvalConfig(episodes=size * (args.repeats + 1), batch=size)

  def compile_evaluator() -> tuple[ev.TaskEvaluator, float]:
    """(the evaluator, its act's compile seconds)."""
    evaluator = runner.task_evaluator(args.task, [spec], eval_config, mesh)
    return evaluator, 0.0 if spec.expert_noise is not None else evaluator.act_compile_s(spec.agent)

  evaluator, act_compile_s = compile_evaluator()
  warm_compile_s = None
  if args.compile_cache and not args.suite:  # what a later process (another checkpoint of this config) pays
    jax.clear_caches()
    warm, warm_act_s = compile_evaluator()
    warm_compile_s = warm.compile_s + warm_act_s
  env = evaluator.env

  def chunk_results(chunk):
    return evaluator.run_chunk(chunk, spec.agent, spec.params, spec.expert_noise)[0]

  chunk_results(0)  # warm-up
  times, success = [], []
  for chunk in range(1, args.repeats + 1):
    start = time.perf_counter()
    results = chunk_results(chunk)
    times.append(time.perf_counter() - start)
    success.append(results["success"])
  median = statistics.median(times)
  return {"agent": agent_name, "task": args.task, "chunk": size, "devices": mesh.devices.size,
          "config": config_name, "image_size": env.config.image_size if env.config.render else None,
          "dtype": args.dtype, "episodes_per_s": size / median, "median_chunk_s": median, "chunk_times_s": times,
          "compile_s": evaluator.compile_s + act_compile_s, "env_compile_s": evaluator.compile_s,
          "act_compile_s": act_compile_s, "compile_warm_s": warm_compile_s, "max_steps": env.max_steps,
          "seconds_for_500": 500 / (size / median), "success": float(np.concatenate(success).mean())}


def bench_suite(args, agent_name: str, mesh) -> dict:
  """Wall time of `mjx-instruct eval`'s loop (runner.evaluate_agents) over several tasks, compiles included."""
  tasks = suite_tasks(args.suite)
  spec, config_name = agent_spec(args, agent_name)
  size = int(args.sizes.split(",")[0])
  start = time.perf_counter()
  report = runner.evaluate_agents({agent_name: spec}, tasks, ev.EvalConfig(episodes=args.episodes, batch=size),
                                  mesh=mesh, compile_workers=args.compile_workers, log=lambda *_: None)
  wall = time.perf_counter() - start
  summaries = report[agent_name]
  return {"agent": agent_name, "suite": tasks, "episodes": args.episodes, "chunk": size, "config": config_name,
          "dtype": args.dtype,
          "compile_workers": args.compile_workers, "compile_cache": args.compile_cache,
          "cache_entries_before": args.cache_entries, "wall_s": wall,
          "compile_s": {t: s["compile_s"] for t, s in summaries.items()},
          "act_compile_s": {t: s["act_compile_s"] for t, s in summaries.items()},
          "run_s": {t: args.episodes / s["episodes_per_s"] for t, s in summaries.items()},
          "minutes_for_74_tasks": wall / len(tasks) * 74 / 60,
          "success": {t: s["success"] for t, s in summaries.items()}}


def bench_suite_in_workers(args, agent_name: str) -> dict:
  """bench_suite's row for the tasks split over args.workers processes of this script, timed from outside."""
  tasks = suite_tasks(args.suite)
  shards = [tasks[k::args.workers] for k in range(min(args.workers, len(tasks)))]
  parts = [f"{args.json or 'suite'}.worker{k}.json" for k in range(len(shards))]
  passed = [f"--{name}={value}" for name, value in (("sizes", args.sizes), ("episodes", args.episodes),
                                                    ("dtype", args.dtype), ("image-size", args.image_size))]
  passed += ["--tiny"] * args.tiny + [f"--override={o}" for o in args.override]
  passed += [f"--compile-cache={args.compile_cache}"] if args.compile_cache else []
  commands = [[sys.executable, __file__, "--suite", ",".join(shard), "--agents", agent_name, "--json", part, *passed]
              for shard, part in zip(shards, parts)]
  start = time.perf_counter()
  codes = processes.run_processes(commands, [part + ".log" for part in parts])
  wall = time.perf_counter() - start
  rows = [json.load(open(part))["results"][0] for part, code in zip(parts, codes) if code == 0]
  if not rows:
    raise SystemExit(f"every worker failed: see {', '.join(part + '.log' for part in parts)}")
  merged = {key: {t: v for row in rows for t, v in row[key].items()}
            for key in ("compile_s", "act_compile_s", "run_s", "success")}
  return {**rows[0], **merged, "suite": tasks, "workers": len(shards), "compile_workers": 1,
          "cache_entries_before": args.cache_entries, "wall_s": wall,
          "failed": [t for shard, code in zip(shards, codes) if code != 0 for t in shard],
          "minutes_for_74_tasks": wall / len(tasks) * 74 / 60}


def suite_tasks(suite: str) -> list[str]:
  """'N' -> the paper's first N tasks; otherwise a comma list of task names."""
  if suite.isdigit():
    return list(registry.PAPER_TASKS[:int(suite)])
  return [t.strip() for t in suite.split(",") if t.strip()]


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
  parser.add_argument("--suite", metavar="N|T1,T2",
                      help="instead: time runner.evaluate_agents over these tasks (N: the paper's first N), "
                           "--episodes each in chunks of the first --sizes, compiles included")
  parser.add_argument("--episodes", type=int, default=500, help="with --suite")
  parser.add_argument("--compile-workers", type=int, default=1, help="with --suite: threads compiling ahead")
  parser.add_argument("--workers", type=int, default=1, help="with --suite: processes sharing the device")
  parser.add_argument("--compile-cache", metavar="DIR",
                      help="a persistent compilation cache: a new folder, whose compiles are then timed again from "
                           "it; with --suite also an earlier run's folder (a warm run)")
  parser.add_argument("--json", help="write all results here")
  args = parser.parse_args()
  # Names only: building the agents would start JAX's backend before the memory settings below.
  unknown = set(args.agents.split(",")) - set(AGENT_NAMES)
  if unknown:
    parser.error(f"--agents: unknown {sorted(unknown)}; choose from {', '.join(AGENT_NAMES)}")
  args.cache_entries = 0
  if args.compile_cache:
    if os.path.exists(args.compile_cache) and not args.suite:
      parser.error(f"--compile-cache {args.compile_cache} exists; pass a new folder so the first compile is cold")
    args.cache_entries = len(os.listdir(args.compile_cache)) if os.path.isdir(args.compile_cache) else 0
    jax.config.update("jax_compilation_cache_dir", os.path.abspath(args.compile_cache))
  args.image_size = args.image_size or (32 if args.tiny else 128)
  if args.workers > 1:  # the workers get the device's memory; this process only times them
    os.environ["XLA_PYTHON_CLIENT_PREALLOCATE"] = "false"
  mesh = parallel.make_mesh(args.devices)
  results = []
  for agent in args.agents.split(","):
    if args.suite:
      row = bench_suite_in_workers(args, agent) if args.workers > 1 else bench_suite(args, agent, mesh)
      results.append(row)
      print(f"{agent:7s} {len(row['suite'])} tasks x {row['episodes']} episodes, {row.get('workers', 1)} process(es) "
            f"x {row['compile_workers']} compile thread(s): {row['wall_s']:.0f} s (compiles "
            f"{sum(row['compile_s'].values()) + sum(row['act_compile_s'].values()):.0f} s, runs "
            f"{sum(row['run_s'].values()):.0f} s); 74 tasks would take {row['minutes_for_74_tasks']:.1f} min")
      continue
    for size in (int(s) for s in args.sizes.split(",")):
      try:
        row = bench(args, agent, size, mesh)
      except jax.errors.JaxRuntimeError as e:  # e.g. out of device memory: record it, go on with the rest
        results.append({"agent": agent, "chunk": size, "error": str(e)[:2000]})
        print(f"{agent:7s} chunk {size:5d}: failed: {str(e).splitlines()[0][:200]}")
        continue
      results.append(row)
      warm = "" if row["compile_warm_s"] is None else f" ({row['compile_warm_s']:.0f} s from the cache)"
      print(f"{agent:7s} chunk {size:5d} on {row['devices']} device(s): {row['episodes_per_s']:8.1f} episodes/s, "
            f"500 episodes in {row['seconds_for_500']:6.1f} s, compile {row['compile_s']:.0f} s (env "
            f"{row['env_compile_s']:.0f} s, act {row['act_compile_s']:.0f} s){warm}")
  if args.json:
    bench_meta.write_results(args.json, list(mesh.devices.flat), results)


if __name__ == "__main__":
  main()
