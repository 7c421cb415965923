"""Where a task's XLA compile time goes: the pieces of one macro step, each jitted on its own.

Closed-loop evaluation compiles each task's env programs (reset, one macro step), and that compile
(most of a minute per task on an H100) is what keeps 74 tasks x 500 episodes over 30 minutes. This times tracing + lowering and
XLA compile separately for, on one env (no vmap):

  mjx.step         one physics substep of the task's scene (the controller scans it)
  mjx.step, <flag> the same with a MuJoCo option changed (contacts off, all constraints off, CG solver),
                   to see which part of MJX's step the compile is spent on
  ik               the controller's plan: multi-start DLS IK to the target and along the segment
  execute          a whole macro step: IK + the substep scan + the gripper logic
  env.step         execute + observation (renders every camera) + success check

    python benchmarks/bench_compile.py --task open_drawer --json compile.json
"""

import argparse
import copy
import dataclasses
import time

import mjx_instruct  # noqa: F401  (sets XLA flags before jax loads)

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from mjx_instruct.tasks import env as env_lib

import bench_meta  # beside this script

VARIANTS = {
    "contacts off": lambda opt: setattr(opt, "disableflags", opt.disableflags | mujoco.mjtDisableBit.mjDSBL_CONTACT),
    "constraints off": lambda opt: setattr(opt, "disableflags",
                                           opt.disableflags | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT),
    "CG solver": lambda opt: setattr(opt, "solver", mujoco.mjtSolver.mjSOL_CG),
}


def time_compile(fn, *args) -> dict:
  start = time.perf_counter()
  lowered = jax.jit(fn).lower(*args)
  lowered_at = time.perf_counter()
  lowered.compile()
  return {"lower_s": lowered_at - start, "compile_s": time.perf_counter() - lowered_at}


def step_with_option(env: env_lib.TaskEnv, edit) -> tuple:
  mj_model = copy.deepcopy(env.scene.mj_model)
  edit(mj_model.opt)
  mx = mjx.put_model(mj_model)
  return (lambda d: mjx.step(mx, d)), mjx.make_data(mx)


def main():
  parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("--task", default="open_drawer")
  parser.add_argument("--image-size", type=int, default=64)
  parser.add_argument("--json", help="write the results here")
  args = parser.parse_args()
  env = env_lib.make(args.task, image_size=args.image_size)
  state = jax.jit(env.reset)(jax.random.PRNGKey(0))
  mx, gripper = env.scene.mjx_model, env.controller.initial_gripper()
  action = jnp.concatenate([env.controller.tcp_pose(state.data)[0] + 0.05, jnp.array([0.0, 1.0, 0.0, 0.0, 1.0])])
  pieces = {"mjx.step": ((lambda d: mjx.step(mx, d)), state.data)}
  for name, edit in VARIANTS.items():
    pieces[f"mjx.step, {name}"] = step_with_option(env, edit)
  pieces["ik"] = ((lambda d: env.controller.plan(d, action[:3], action[3:7])), state.data)
  pieces["execute"] = ((lambda d: env.controller.execute(mx, d, gripper, action)), state.data)
  pieces["env.step"] = ((lambda s: env.step(s, action)), state)
  rows = []
  for name, (fn, arg) in pieces.items():
    row = {"piece": name, **time_compile(fn, arg)}
    rows.append(row)
    print(f"{name:28s} trace + lower {row['lower_s']:6.1f} s   XLA compile {row['compile_s']:6.1f} s", flush=True)
  if args.json:
    bench_meta.write_results(args.json, jax.devices()[:1], rows, task=args.task, image_size=args.image_size,
                             cameras=list(env.config.cameras), mujoco=mujoco.__version__,
                             controller=dataclasses.asdict(env.config.controller))


if __name__ == "__main__":
  main()
