"""The `mjx-instruct` command line."""

import argparse
import json
import os
import sys
import time

import mjx_instruct  # noqa: F401  (sets the XLA CPU flag before jax loads)

QUICKSTART_TASKS = ("reach_target", "push_button", "pick_and_lift")


def _cmd_tasks(args) -> int:
  from mjx_instruct.tasks import registry
  available = set(registry.available_tasks())
  groups = [args.group] if args.group else list(registry.GROUPS)
  for group in groups:
    if group not in registry.GROUPS:
      print(f"unknown group {group!r}; groups: {', '.join(registry.GROUPS)}", file=sys.stderr)
      return 2
    print(f"{group}:")
    for name in registry.GROUPS[group]:
      if name in available:
        task = registry.make_task(name)
        print(f"  {name:36s} {task.variation_count:4d} variations, <= {task.max_steps:2d} macro steps: "
              f"\"{task.instructions(0)[0]}\"")
      else:
        print(f"  {name:36s} (not implemented yet)")
  print(f"\n{len(available)} of {len(registry.PAPER_TASKS)} paper tasks implemented.")
  return 0


def _rollout_frames(env, rng, variation):
  """Runs the expert on one episode; returns per-step observations and the final state."""
  import jax
  reset, step = jax.jit(env.reset), jax.jit(env.step)
  state = reset(rng, variation)
  frames = [state.obs["rgb"]]
  for t in range(env.max_steps):
    state = step(state, state.info["expert_actions"][t])
    frames.append(state.obs["rgb"])
    if bool(state.done):
      break
  return frames, state


def _cmd_render(args) -> int:
  import jax
  import numpy as np
  from mjx_instruct.sim import image_io
  from mjx_instruct.sim.scene import CAMERAS
  from mjx_instruct.tasks import env as env_lib
  env = env_lib.make(args.task, image_size=args.size, cameras=CAMERAS)
  env.task.check_variation(args.variation)
  os.makedirs(args.out, exist_ok=True)
  frames, state = _rollout_frames(env, jax.random.PRNGKey(args.seed), args.variation)
  print(f"{args.task} v{args.variation}: \"{env.instruction(args.variation, int(state.info['paraphrase']))}\"; "
        f"success={bool(state.info['success'])} after {int(state.info['step'])} macro steps")
  for cam in CAMERAS:
    image_io.save_png(os.path.join(args.out, f"{cam}.png"), np.asarray(frames[0][cam]))
  strip = [np.concatenate([np.asarray(f[c]) for c in CAMERAS], axis=1) for f in frames]
  image_io.save_gif(os.path.join(args.out, "episode.gif"), strip, fps=2)
  print(f"wrote {', '.join(c + '.png' for c in CAMERAS)} and episode.gif to {args.out}")
  return 0


def _cmd_quickstart(args) -> int:
  """Expert rollouts of a few tasks in parallel inside one jit each: success per task and episodes/s."""
  import jax
  import numpy as np
  from mjx_instruct.tasks import env as env_lib
  results = {}
  print(f"devices: {jax.devices()}; {args.episodes} parallel episodes per task, images {args.size}px")
  for name in args.tasks.split(","):
    env = env_lib.make(name, image_size=args.size)
    batch = env_lib.BatchedEnv(env, args.episodes)
    run = jax.jit(lambda rng, batch=batch, env=env: jax.vmap(lambda s: env_lib.rollout_expert(env, s))(batch.reset(rng)))
    t0 = time.perf_counter()
    compiled = run.lower(jax.random.PRNGKey(args.seed)).compile()
    t1 = time.perf_counter()
    final = jax.block_until_ready(compiled(jax.random.PRNGKey(args.seed)))
    t2 = time.perf_counter()
    success = np.asarray(final.info["success"])
    results[name] = {"success": float(success.mean()), "episodes": args.episodes,
                     "episodes_per_s": args.episodes / (t2 - t1), "compile_s": t1 - t0,
                     "example_instruction": env.instruction(0, 0)}
    print(f"  {name:16s} expert success {success.mean():6.1%}   {args.episodes / (t2 - t1):7.1f} episodes/s "
          f"(compile {t1 - t0:.0f} s)  e.g. \"{env.instruction(0, 0)}\"")
  if args.out:
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
      json.dump(results, f, indent=2)
    print(f"wrote {args.out}")
  return 0


def _cmd_demos(args) -> int:
  """Expert demonstrations into a dataset folder (resumable): progress bar, then a per-task table."""
  import tqdm
  from mjx_instruct.data import demos, splits
  tasks = demos.resolve_tasks(args.tasks)
  split_config = splits.SplitConfig.create(args.val_fraction, splits.parse_heldout(args.holdout_variations),
                                           splits.parse_heldout(args.holdout_paraphrases))
  config = demos.DemoConfig(tasks=tasks, per_variation=args.per_variation, per_task=args.per_task,
                            image_size=args.size, batch=args.batch, seed=args.seed, depth=args.depth,
                            max_attempts=args.max_attempts, splits=split_config)
  total = sum(demos.task_metadata(config, t, i)["episodes_requested"] for i, t in enumerate(tasks))
  t0 = time.perf_counter()
  with tqdm.tqdm(total=total, unit="demo", desc="demos", dynamic_ncols=True) as bar:
    def progress(task, count):
      bar.set_postfix_str(task)
      bar.update(count)
    try:
      summary = demos.generate(config, args.out, progress=progress)
    except RuntimeError as e:  # an expert that keeps failing; finished chunks stay on disk
      print(f"mjx-instruct demos: {e}", file=sys.stderr)
      return 1
  wall = time.perf_counter() - t0
  print(f"\n{'task':24s} {'demos':>7s} {'attempts':>9s} {'expert success':>15s} {'new':>6s} {'new demos/s':>12s} "
        f"{'compile s':>10s}")
  for task, row in summary.items():
    rate = row.new_demos / row.seconds if row.seconds else float("nan")
    print(f"{task:24s} {row.demos:7d} {row.attempts:9d} {row.success_rate:15.1%} {row.new_demos:6d} {rate:12.1f} "
          f"{row.compile_seconds:10.0f}")
  new = sum(r.new_demos for r in summary.values())
  print(f"wrote {new} new demos to {args.out} in {wall:.0f} s (incl. compiling); "
        f"{total - new} were already there")
  return 0


def _cmd_pretrain(args) -> int:
  """M3AE pretraining on rendered image-caption pairs; prints the linear-probe table at the end."""
  import dataclasses
  from mjx_instruct.train import pretrain_encoder as pretrain_lib
  fields = {f.name: f for f in dataclasses.fields(pretrain_lib.PretrainConfig)}
  values = {}
  for item in args.set:
    key, sep, raw = item.partition("=")
    if not sep or key not in fields:
      raise ValueError(f"bad --set {item!r}: use key=value with key one of {sorted(fields)}")
    values[key] = None if raw.lower() == "none" else (raw if key == "model" else int(float(raw)) if "." not in raw
                                                      and "e" not in raw else float(raw))
  summary = pretrain_lib.pretrain_encoder(pretrain_lib.PretrainConfig(**values), args.out, stop_after=args.stop_after)
  if summary is None:
    return 0
  print(f"\nlinear probe on held-out single-object scenes ({args.out}/summary.json):")
  print(f"  {'features':12s} " + " ".join(f"{p:>9s}" for p in summary["probe"]["chance"]))
  for name, accuracies in summary["probe"].items():
    print(f"  {name:12s} " + " ".join(f"{a:9.1%}" for a in accuracies.values()))
  return 0


def main(argv=None) -> int:
  parser = argparse.ArgumentParser(prog="mjx-instruct", description=__doc__)
  sub = parser.add_subparsers(dest="command", required=True)
  p = sub.add_parser("tasks", help="list tasks, groups, variation counts and example instructions")
  p.add_argument("--group", help="only this group, e.g. Precision")
  p.set_defaults(func=_cmd_tasks)
  p = sub.add_parser("render", help="render an expert episode: a PNG per camera and an animated GIF")
  p.add_argument("--task", required=True)
  p.add_argument("--variation", type=int, default=0)
  p.add_argument("--seed", type=int, default=0)
  p.add_argument("--size", type=int, default=128)
  p.add_argument("--out", required=True)
  p.set_defaults(func=_cmd_render)
  p = sub.add_parser("quickstart", help="the small embedded default: parallel expert episodes of a few tasks")
  p.add_argument("--tasks", default=",".join(QUICKSTART_TASKS))
  p.add_argument("--episodes", type=int, default=16)
  p.add_argument("--size", type=int, default=64)
  p.add_argument("--seed", type=int, default=0)
  p.add_argument("--out", default="out/quickstart.json")
  p.set_defaults(func=_cmd_quickstart)
  p = sub.add_parser("demos", help="generate expert demonstrations into a dataset folder (resumable)")
  p.add_argument("--tasks", required=True, help="comma-separated task names, or 'all'")
  count = p.add_mutually_exclusive_group(required=True)
  count.add_argument("--per-variation", type=int, help="demos for every variation")
  count.add_argument("--per-task", type=int, help="demos per task, spread evenly over its variations")
  p.add_argument("--out", required=True, help="dataset folder (created; re-run the same command to resume)")
  p.add_argument("--size", type=int, default=128, help="image height = width in pixels")
  p.add_argument("--batch", type=int, default=64, help="episodes per jitted rollout (and per chunk on disk)")
  p.add_argument("--seed", type=int, default=0)
  p.add_argument("--depth", action="store_true", help="also store depth images")
  p.add_argument("--val-fraction", type=float, default=0.1, help="episodes (by seed) in the validation split")
  p.add_argument("--holdout-variations", action="append", metavar="TASK:IDS",
                 help="variations for the unseen_variation split, e.g. push_buttons:0-19 (repeatable)")
  p.add_argument("--holdout-paraphrases", action="append", metavar="TASK:IDS",
                 help="paraphrase indices for the unseen_paraphrase split, e.g. push_buttons:2 (repeatable)")
  p.add_argument("--max-attempts", type=int, default=50, help="rollout batches per chunk before giving up")
  p.set_defaults(func=_cmd_demos)
  p = sub.add_parser("pretrain", help="pretrain the M3AE encoder on rendered image-caption pairs (resumable)")
  p.add_argument("--out", required=True, help="run directory (re-run the same command to resume)")
  p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                 help="PretrainConfig field, e.g. --set steps=2000 --set model=B/16 --set width=none")
  p.add_argument("--stop-after", type=int, help="stop after this many steps in total (run in stages)")
  p.set_defaults(func=_cmd_pretrain)
  args = parser.parse_args(argv)
  try:
    return args.func(args)
  except ValueError as e:  # bad input: a one-line message naming the problem
    print(f"mjx-instruct {args.command}: error: {e}", file=sys.stderr)
    return 2


if __name__ == "__main__":
  sys.exit(main())
