"""Orbax checkpoints of a training run: <run_dir>/checkpoints/<step>/{state, config, manifest}.

Saves are asynchronous (training continues while the previous save is written) and atomic (Orbax
writes a temporary folder and renames it), so a run killed at any moment leaves only complete
checkpoints. Kept: the latest `keep_checkpoints` plus the best `keep_best` by `best_metric`.

Restoring takes an abstract target with the caller's shardings, so a run saved on 8 devices
restores onto 1 (or 16): the arrays are resharded on read.
"""

from __future__ import annotations

import os

import jax
import orbax.checkpoint as ocp
from orbax.checkpoint.checkpoint_managers import preservation_policy as preservation

from mjx_instruct.train import config as config_lib

ITEMS = ("state", "config", "manifest")
CHECKPOINT_DIR = "checkpoints"


def checkpoint_dir(run_dir: str) -> str:
  return os.path.join(os.path.abspath(run_dir), CHECKPOINT_DIR)


def make_manager(run_dir: str, config: config_lib.TrainConfig | None = None, read_only: bool = False
                 ) -> ocp.CheckpointManager:
  """A manager for run_dir; read_only (no config needed) for evaluation and inspection."""
  if read_only:
    options = ocp.CheckpointManagerOptions(read_only=True, create=False)
  else:
    policies = [preservation.LatestN(config.keep_checkpoints)]
    best_fn = None
    if config.keep_best > 0:
      key = config.best_metric
      best_fn = lambda m: m[key]  # noqa: E731
      policies.append(preservation.BestN(get_metric_fn=best_fn, reverse=config.best_mode == "min",
                                         n=config.keep_best, keep_checkpoints_without_metrics=False))
    # best_fn also makes Orbax store each save's metrics (it writes none without it).
    options = ocp.CheckpointManagerOptions(preservation_policy=preservation.AnyPreservationPolicy(policies),
                                           best_fn=best_fn, best_mode=config.best_mode,
                                           enable_async_checkpointing=True, create=True)
  return ocp.CheckpointManager(checkpoint_dir(run_dir), options=options, item_names=ITEMS)


def save(manager: ocp.CheckpointManager, step: int, state, config: config_lib.TrainConfig, manifest: dict,
         metrics: dict[str, float] | None) -> None:
  args = ocp.args.Composite(state=ocp.args.StandardSave(state),
                            config=ocp.args.JsonSave(config_lib.to_dict(config)),
                            manifest=ocp.args.JsonSave(manifest))
  manager.save(step, args=args, metrics=metrics, force=True)


def restore_state(manager: ocp.CheckpointManager, step: int, abstract_state):
  """abstract_state: jax.ShapeDtypeStruct leaves carrying the target shardings."""
  return manager.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(abstract_state)))["state"]


def read_json(manager: ocp.CheckpointManager, step: int, item: str) -> dict:
  return manager.restore(step, args=ocp.args.Composite(**{item: ocp.args.JsonRestore()}))[item]


def resolve_step(manager: ocp.CheckpointManager, which: str | int = "latest", best_metric: str = "val_loss",
                 best_mode: str = "min") -> int:
  """"latest", "best" (by best_metric among kept checkpoints that recorded it) or a step number."""
  steps = manager.all_steps()
  if not steps:
    raise ValueError(f"no checkpoints in {manager.directory}; train first (mjx-instruct train --run-dir ...)")
  if which == "latest":
    return max(steps)
  if which == "best":
    scored = [(manager.metrics(s) or {}).get(best_metric) for s in steps]
    candidates = [(v, s) for v, s in zip(scored, steps) if v is not None]
    if not candidates:
      raise ValueError(f"no checkpoint in {manager.directory} recorded {best_metric!r}; use --step latest")
    return (min if best_mode == "min" else max)(candidates)[1]
  step = int(which)
  if step not in steps:
    raise ValueError(f"no checkpoint for step {step} in {manager.directory}; available: {sorted(steps)}")
  return step


def abstract_like(tree, sharding: jax.sharding.Sharding):
  """ShapeDtypeStructs of tree's leaves, all with `sharding`."""
  return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding), tree)
