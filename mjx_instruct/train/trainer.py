"""The behaviour-cloning loop: data parallel, resumable, logged.

    result = train(config, "runs/bc", demos)          # demos: Demonstrations (data_source.py)

Run directory:
  config.json                      the run's config; a re-run with a different one is refused
  checkpoints/<step>/{state, config, manifest}   Orbax, async, latest N + best N by config.best_metric
  metrics.jsonl, tensorboard/      training and validation metrics
  features/<key>.npy               frozen-encoder feature cache (when the encoder is frozen)

Re-running the same command after a kill restores the last complete checkpoint and continues; since
the batch of step s and its RNG depend only on (seed, s), the parameters equal an uninterrupted
run's. `validators` are extra validation functions (step, model, state) -> {name: value} run at each
checkpoint (e.g. closed-loop success, wired in by the CLI: train must not import eval).
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Sequence

import jax
import numpy as np
from jax.sharding import Mesh
from tqdm import tqdm

from mjx_instruct.data import loader as loader_lib
from mjx_instruct.data import splits as splits_lib
from mjx_instruct.data.store import Dataset
from mjx_instruct.train import checkpoint as ckpt
from mjx_instruct.train import config as config_lib
from mjx_instruct.train import feature_cache
from mjx_instruct.train import parallel
from mjx_instruct.train import step as step_lib
from mjx_instruct.train.data_source import WindowSampler
from mjx_instruct.train.metrics_log import MetricsLog
from mjx_instruct.train.model import BCModel

CONFIG_FILE = "config.json"
Validator = Callable[[int, BCModel, step_lib.TrainState], dict]


@dataclasses.dataclass(frozen=True)
class Demonstrations:
  """What training reads: per-task sources of the train and validation episodes (data/loader.py), the
  image size and camera order, and a manifest saved with every checkpoint (dataset path and config,
  tasks, and "seen_instructions" {task: [[variation, paraphrase], ...]} of the training episodes)."""

  train: list[loader_lib.TaskSource]
  val: list[loader_lib.TaskSource]
  image_size: int
  cameras: tuple[str, ...]
  manifest: dict


def open_demonstrations(data: config_lib.DataConfig) -> Demonstrations:
  """The dataset folder data.path (written by the data stage), restricted to data.tasks."""
  if not data.path:
    raise ValueError("no dataset given: override data.path=DIR (a folder written by `mjx-instruct demos`)")
  dataset = Dataset.open(data.path, verify="lazy")
  tasks = list(data.tasks) or list(dataset.tasks)
  train = loader_lib.sources_from_dataset(dataset, data.train_split, tasks)
  val = [s for s in loader_lib.sources_from_dataset(dataset, data.val_split, tasks) if len(s.episodes)]
  seen = {}
  for task in tasks:
    split = dataset.load(task, "split") == splits_lib.SPLITS.index(data.train_split)
    pairs = np.stack([dataset.load(task, "variation")[split], dataset.load(task, "paraphrase")[split]], axis=1)
    seen[task] = sorted({(int(v), int(p)) for v, p in pairs})
  config = dataset.config
  manifest = {"dataset": os.path.abspath(data.path), "dataset_config": config, "tasks": tasks,
              "seen_instructions": {t: [list(x) for x in pairs] for t, pairs in seen.items()}}
  return Demonstrations(train, val, int(config["image_size"]), tuple(config["cameras"]), manifest)


@dataclasses.dataclass
class TrainResult:
  run_dir: str
  step: int
  state: step_lib.TrainState
  model: BCModel
  history: list[dict]
  resumed_from: int | None
  complete: bool = True  # False when a deadline stopped the run early (re-run to continue)


def check_run_dir(config: config_lib.TrainConfig, run_dir: str) -> None:
  """Writes config.json for a new run (process 0 of a multi-host run); refuses (ValueError, nothing touched) a
  run dir whose config differs."""
  path = os.path.join(run_dir, CONFIG_FILE)
  if os.path.exists(path):
    with open(path) as f:
      saved = config_lib.from_dict(json.load(f))
    diff = config_lib.differences(saved, config)
    if diff:
      raise ValueError(f"run dir {run_dir!r} was started with a different config ({'; '.join(diff)}). "
                       "Use a new --run-dir, or repeat the original --config/--override values to resume it")
    return
  if os.path.isdir(ckpt.checkpoint_dir(run_dir)) and os.listdir(ckpt.checkpoint_dir(run_dir)):
    raise ValueError(f"run dir {run_dir!r} has checkpoints but no {CONFIG_FILE}; refusing to guess its config")
  os.makedirs(run_dir, exist_ok=True)
  if jax.process_index() != 0:  # multi-host: every process runs the same command; one writes it down
    return
  tmp = f"{path}.tmp{os.getpid()}"
  with open(tmp, "w") as f:
    f.write(config_lib.to_json(config))
  os.replace(tmp, path)


def abstract_state(model: BCModel, optimizer, sharding) -> step_lib.TrainState:
  shapes = jax.eval_shape(lambda rng: step_lib.init_state(model, optimizer, rng), jax.random.key(0))
  return ckpt.abstract_like(shapes, sharding)


# Cached features up to this size live on every device (gathered there by row); larger sets are gathered
# on the host each step (e.g. 74 tasks of B/16 features at the paper's sizes, ~20 GB).
DEVICE_TABLE_LIMIT_BYTES = 8 << 30


def _device_feature_tables(data: WindowSampler, val_data: WindowSampler | None, replicated, log):
  """(train table, validation table) on the devices, or None to gather features on the host."""
  if data.per_step_key != "features":
    return None
  samplers = [data] + ([val_data] if val_data else [])
  nbytes = sum(int(np.prod(s.per_step["features"].shape)) * s.per_step["features"].dtype.itemsize
               for sampler in samplers for s in sampler.sources)
  if nbytes > DEVICE_TABLE_LIMIT_BYTES:
    log(f"cached features take {nbytes / 2**30:.1f} GiB: gathered on the host every step")
    return None
  tables = [jax.device_put(sampler.feature_table(), replicated) for sampler in samplers]
  return tables[0], (tables[1] if val_data else None)


def _validate(eval_step, state, val_data: WindowSampler | None, batch: int, mesh: Mesh,
              table_rows: bool = False) -> dict[str, float]:
  if val_data is None:
    return {}
  totals = None
  for local in val_data.sequential_batches(batch, table_rows):
    sums = jax.device_get(eval_step(state, parallel.global_batch_array(step_lib.step_inputs(local), batch, mesh)))
    totals = sums if totals is None else {k: totals[k] + sums[k] for k in totals}
  return step_lib.finish_validation({k: float(v) for k, v in totals.items()})


def train(config: config_lib.TrainConfig, run_dir: str, demos: Demonstrations, *, mesh: Mesh | None = None,
          validators: Sequence[Validator] = (), progress: bool = True, log=print,
          on_step: Callable[[int, step_lib.TrainState], None] | None = None,
          deadline: float | None = None) -> TrainResult:
  """Trains (or resumes) to config.steps. on_step(step, state) runs after every step (tests kill there).
  deadline: a time.monotonic() value; once passed, the run checkpoints and returns with complete=False
  (experiments run in bounded stages)."""
  mesh = mesh or parallel.make_mesh()
  parallel.check_divisible(config.global_batch, mesh)
  if len(demos.cameras) != config.policy.num_cameras:
    raise ValueError(f"the dataset has {len(demos.cameras)} cameras {demos.cameras} but policy.num_cameras="
                     f"{config.policy.num_cameras}; override policy.num_cameras={len(demos.cameras)}")
  if config.keep_best > 0 and not validators and not demos.val:
    raise ValueError(f"keep_best > 0 needs validation metrics but the {config.data.val_split!r} split is empty; "
                     "make a dataset with validation episodes or override keep_best=0")
  text_length = demos.train[0].tokens.shape[1]
  if text_length != config.encoder.text_length:
    raise ValueError(f"the dataset's instructions have {text_length} tokens but encoder.text_length="
                     f"{config.encoder.text_length}; override encoder.text_length={text_length} (evaluation "
                     "tokenizes with the same length)")
  model = BCModel.create(config, demos.image_size)
  optimizer = step_lib.make_optimizer(config.optim, config.steps)  # validates the schedule before anything is written
  check_run_dir(config, run_dir)
  replicated = parallel.replicated(mesh)
  manifest = dict(demos.manifest, image_size=demos.image_size, cameras=list(demos.cameras))

  manager = ckpt.make_manager(run_dir, config)
  resumed_from = manager.latest_step()
  if resumed_from is not None:
    state = ckpt.restore_state(manager, resumed_from, abstract_state(model, optimizer, replicated))
    log(f"resuming {run_dir} from step {resumed_from}")
  else:
    loaded = model.initial_params(jax.random.key(config.seed))  # (trainable, frozen) incl. any checkpoint
    init = jax.jit(lambda t, f: step_lib.TrainState(step=jax.numpy.int32(0), params=t, frozen=f,
                                                    opt_state=optimizer.init(t)), out_shardings=replicated)
    state = init(*loaded)

  train_sources, val_sources = demos.train, demos.val
  if model.caches_features and train_sources[0].per_step_key == "images":
    cache_dir = os.path.join(run_dir, "features") if config.encoder.cache_on_disk else None
    train_sources, val_sources = feature_cache.with_cached_features(
        model, BCModel.encoder_params(state.params, state.frozen), [train_sources, val_sources], cache_dir, log)
  data = WindowSampler(train_sources, config.policy.context, config.global_batch, config.seed)
  val_data = WindowSampler(val_sources, config.policy.context, config.global_batch, config.seed) if val_sources else None

  batch_sharding = parallel.batch_sharding(mesh)
  train_fn, eval_fn = step_lib.make_train_step(model, optimizer, config), step_lib.make_eval_step(model)
  tables = _device_feature_tables(data, val_data, replicated, log)
  if tables:  # cached features cross to the devices once; batches carry rows into them
    train_table, val_table = tables
    table_step = jax.jit(step_lib.with_feature_table(train_fn), in_shardings=(replicated, batch_sharding, replicated),
                         out_shardings=(replicated, replicated), donate_argnums=0)
    table_eval = jax.jit(step_lib.with_feature_table(eval_fn), in_shardings=(replicated, batch_sharding, replicated),
                         out_shardings=replicated)
    train_step = lambda state, batch: table_step(state, batch, train_table)
    eval_step = lambda state, batch: table_eval(state, batch, val_table)
  else:
    train_step = jax.jit(train_fn, in_shardings=(replicated, batch_sharding), out_shardings=(replicated, replicated),
                         donate_argnums=0)
    eval_step = jax.jit(eval_fn, in_shardings=(replicated, batch_sharding), out_shardings=replicated)
  table_rows = bool(tables)
  rows = parallel.process_rows(config.global_batch, mesh)
  metrics_log = MetricsLog(run_dir) if jax.process_index() == 0 else None
  start = int(jax.device_get(state.step))
  history: list[dict] = []
  bar = tqdm(total=config.steps, initial=start, unit="step", disable=not progress or jax.process_index() != 0,
             dynamic_ncols=True)
  window_start, window_time = start, time.perf_counter()
  try:
    for step in range(start, config.steps):
      batch = parallel.global_batch_array(step_lib.step_inputs(data.batch(step, rows, table_rows)),
                                          config.global_batch, mesh)
      state, metrics = train_step(state, batch)
      done = step + 1
      bar.update(1)
      if on_step is not None:
        on_step(done, state)
      if done % config.log_every == 0 or done == config.steps:
        host = {k: float(v) for k, v in jax.device_get(metrics).items()}
        now = time.perf_counter()
        host["steps_per_s"] = (done - window_start) / max(now - window_time, 1e-9)
        window_start, window_time = done, now
        if host["all_finite"] < 1.0:
          raise FloatingPointError(f"non-finite loss or gradient at step {done} (update skipped): {host}")
        history.append(dict(host, step=done))
        bar.set_postfix(loss=f"{host['loss']:.4f}", pos_err=f"{host['position_error']:.3f}")
        if metrics_log:
          metrics_log.write(done, "train", host)
      out_of_time = deadline is not None and time.monotonic() >= deadline and done < config.steps
      if done % config.checkpoint_every == 0 or done == config.steps or out_of_time:
        val = _validate(eval_step, state, val_data, config.global_batch, mesh, table_rows)
        for validator in validators:
          val.update(validator(done, model, state))
        if val and config.best_metric not in val and config.keep_best > 0:
          raise ValueError(f"best_metric={config.best_metric!r} is not among the validation metrics "
                           f"{sorted(val)}; override best_metric or keep_best=0")
        if val:
          history.append(dict(val, step=done, kind="val"))
          if metrics_log:
            metrics_log.write(done, "val", val)
          log(f"step {done}: " + ", ".join(f"{k} {v:.4g}" for k, v in sorted(val.items())))
        ckpt.save(manager, done, state, config, manifest, val or None)
      if out_of_time:
        log(f"deadline reached at step {done} of {config.steps}; re-run to continue")
        break
  finally:
    bar.close()
    manager.wait_until_finished()
    manager.close()
    if metrics_log:
      metrics_log.close()
  final_step = int(jax.device_get(state.step))
  return TrainResult(run_dir, final_step, state, model, history, resumed_from, complete=final_step >= config.steps)
