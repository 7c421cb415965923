"""Simulation throughput: physics env-steps/s, macro-steps/s and rendered images/s.

    python benchmarks/bench_sim.py --task pick_and_lift --batch 1024 4096 --size 64 128 --out sim.jsonl

Every number is the median of --repeats timed calls after two warm-up calls (the first compiles,
the second catches dtype-driven recompiles). Physics: a lax.scan of --physics-steps mjx.step calls
over the batch. Macro: one env.step per env (IK + substeps + success test), no rendering.
Render: the env's renderer for all cameras of every env.
"""

import argparse
import json
import statistics
import time

import mjx_instruct  # noqa: F401  (XLA CPU flag before jax)
import jax
from mujoco import mjx

from mjx_instruct.sim.render import Renderer
from mjx_instruct.sim.scene import DEFAULT_CAMERAS
from mjx_instruct.tasks import env as env_lib


def _median_seconds(fn, arg, repeats):
  for _ in range(2):
    jax.block_until_ready(fn(arg))
  times = []
  for _ in range(repeats):
    t = time.perf_counter()
    jax.block_until_ready(fn(arg))
    times.append(time.perf_counter() - t)
  return statistics.median(times)


def main():
  p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--task", default="pick_and_lift")
  p.add_argument("--batch", type=int, nargs="+", default=[1024, 4096])
  p.add_argument("--size", type=int, nargs="+", default=[64, 128])
  p.add_argument("--physics-steps", type=int, default=100)
  p.add_argument("--repeats", type=int, default=5)
  p.add_argument("--skip", nargs="*", default=[], choices=["physics", "macro", "render"])
  p.add_argument("--out")
  args = p.parse_args()

  device = jax.devices()[0]
  env = env_lib.make(args.task, render=False)
  rows = []
  for batch in args.batch:
    benv = env_lib.BatchedEnv(env, batch)
    state = jax.jit(benv.reset)(jax.random.PRNGKey(0))
    row = {"task": args.task, "batch": batch, "device": device.device_kind, "platform": device.platform}

    def record(key, value):  # printed as measured, so a run cut off by a time limit still reports
      row[key] = value
      print(f"batch {batch}: {key} = {value:,.1f}", flush=True)
    if "physics" not in args.skip:
      mx = env.scene.mjx_model

      @jax.jit
      def physics(d):
        return jax.lax.scan(lambda d, _: (jax.vmap(lambda x: mjx.step(mx, x))(d), None), d, None,
                            length=args.physics_steps)[0]

      seconds = _median_seconds(physics, state.data, args.repeats)
      record("physics_env_steps_per_s", batch * args.physics_steps / seconds)
    if "macro" not in args.skip:
      step = jax.jit(benv.step)
      actions = state.info["expert_actions"][:, 0]
      seconds = _median_seconds(lambda s: step(s, actions), state, args.repeats)
      record("macro_steps_per_s", batch / seconds)
      row["substeps_per_macro_step"] = env.config.controller.substeps
    if "render" not in args.skip:
      for size in args.size:
        renderer = Renderer.create(env.scene.mj_model, DEFAULT_CAMERAS, size, size)
        render = jax.jit(jax.vmap(renderer.render))
        rgba = state.info["episode"].geom_rgba
        seconds = _median_seconds(lambda d: render(d, rgba), state.data, args.repeats)
        record(f"images_per_s_{size}px", batch * len(DEFAULT_CAMERAS) / seconds)
    rows.append(row)
    print(json.dumps(row), flush=True)
    if args.out:
      with open(args.out, "a") as f:
        f.write(json.dumps(row) + "\n")
  print(f"\n{'batch':>6} {'physics steps/s':>16} {'macro steps/s':>14} " +
        " ".join(f"{f'img/s {s}px':>12}" for s in args.size))
  for r in rows:
    print(f"{r['batch']:6d} {r.get('physics_env_steps_per_s', 0):16.0f} {r.get('macro_steps_per_s', 0):14.1f} " +
          " ".join(f"{r.get(f'images_per_s_{s}px', 0):12.0f}" for s in args.size))


if __name__ == "__main__":
  main()
