"""Training windows over demonstrations: shuffled, multi-task, augmented, optionally sharded.

    sources = sources_from_dataset(Dataset.open("data/demos"), split="train")
    loader = WindowLoader(sources, batch_size=512, history=4, seed=0, jitter=JitterConfig())
    batch = next(loader)

A window for step t of an episode covers steps t-h+1..t, right-aligned: slot h-1 is step t; slots
before the episode start are padding (step_mask 0, inputs zero). Every batch is a dict:
  images        uint8   [B, h, K, H, W, 3]  (or "features" [B, h, ...]: whatever per-step source was given)
  tokens        int32   [B, L]   instruction ids;  padding_mask float32 [B, L] (1.0 = pad)
  proprio       float32 [B, h, 4]
  prev_actions  float32 [B, h, 8]  the action of the previous step; zeros at an episode's first step
  actions       float32 [B, h, 8]  the expert action at each slot (targets)
  step_mask     float32 [B, h]     1 = real step
  task_id, variation, episode, step   int32 [B]   (episode indexes the task's episodes; step = t)
With an empty per_step mapping the batch carries no per-step inputs: a trainer holding features
on the device gathers them itself from (task_id, episode, step - h + 1 + j) where step_mask is 1.

Sampling is epoch-free: each task draws its (episode, step) windows from its own stream of
random permutations, and each batch slot picks a task (uniformly unless `task_weights`). All
randomness comes from `seed` (and the process index on multi-host), so a seed fixes the stream.
"""

from __future__ import annotations

import dataclasses
import functools
import queue
import threading
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import numpy as np

from mjx_instruct.data import splits as splits_lib
from mjx_instruct.data.augment import JitterConfig, rgb_jitter
from mjx_instruct.data.store import Dataset

PER_STEP_KEYS = ("images", "features")


@dataclasses.dataclass(frozen=True, eq=False)
class TaskSource:
  """One task's episodes. N episodes, S = max steps; arrays may be numpy or store.ChunkedArray (memory-mapped).

  per_step: {"images": uint8 [N, S, K, H, W, 3]}, or {"features": [N, S, ...]}, or {} (indices only).
  episodes: the indices (into N) to sample from, e.g. one split; None = all.
  """
  name: str
  task_id: int
  per_step: Mapping[str, Any]
  proprio: np.ndarray       # float32 [N, S, 4]
  actions: np.ndarray       # float32 [N, S, 8]
  lengths: np.ndarray       # int32 [N] valid steps per episode
  tokens: np.ndarray        # int32 [N, L]
  padding_mask: np.ndarray  # float32 [N, L]
  variation: np.ndarray     # int32 [N]
  episodes: np.ndarray | None = None

  def __post_init__(self):
    if len(self.per_step) > 1 or not set(self.per_step) <= set(PER_STEP_KEYS):
      raise ValueError(f"per_step must hold one of {PER_STEP_KEYS} or nothing, got {list(self.per_step)}")
    n, s = self.actions.shape[:2]
    for name, value in [("proprio", self.proprio), *self.per_step.items()]:
      if tuple(value.shape[:2]) != (n, s):
        raise ValueError(f"task {self.name!r}: {name} has shape {tuple(value.shape)}, expected ({n}, {s}, ...) "
                         "like actions")
    for name, value in (("lengths", self.lengths), ("tokens", self.tokens), ("padding_mask", self.padding_mask),
                        ("variation", self.variation)):
      if len(value) != n:
        raise ValueError(f"task {self.name!r}: {name} has {len(value)} rows, expected {n} episodes")
    if np.any(np.asarray(self.lengths) < 1) or np.any(np.asarray(self.lengths) > s):
      raise ValueError(f"task {self.name!r}: episode lengths must be in 1..{s}")

  @property
  def per_step_key(self) -> str | None:
    return next(iter(self.per_step), None)

  def replace(self, **changes) -> "TaskSource":
    """A copy with fields replaced, e.g. per_step={"features": cached_features} for a frozen encoder."""
    return dataclasses.replace(self, **changes)


def sources_from_dataset(dataset: Dataset, split: str | None = "train",
                         tasks: Sequence[str] | None = None) -> list[TaskSource]:
  """One TaskSource per task with episodes of `split` (one of splits.SPLITS; None = every episode).

  Images stay memory-mapped; the small per-step arrays are loaded into memory.
  """
  if split is not None and split not in splits_lib.SPLITS:
    raise ValueError(f"unknown split {split!r}; choose one of {splits_lib.SPLITS} or None for all episodes")
  out = []
  for task in tasks if tasks is not None else dataset.tasks:
    episodes = None
    if split is not None:
      episodes = np.flatnonzero(dataset.load(task, "split") == splits_lib.SPLITS.index(split))
    out.append(TaskSource(
        name=task, task_id=int(dataset.task_meta(task)["task_id"]), per_step={"images": dataset.array(task, "rgb")},
        proprio=dataset.load(task, "proprio"), actions=dataset.load(task, "actions"),
        lengths=dataset.load(task, "length"), tokens=dataset.load(task, "tokens"),
        padding_mask=dataset.load(task, "padding_mask"), variation=dataset.load(task, "variation"),
        episodes=episodes))
  return out


def _gather(array, episodes: np.ndarray, steps: np.ndarray) -> np.ndarray:
  if hasattr(array, "gather"):
    return array.gather(episodes, steps)
  return np.asarray(array[episodes, steps])


class _Stream:
  """Endless shuffled (episode, step) pairs of one task: a new permutation each pass."""

  def __init__(self, source: TaskSource):
    episodes = np.arange(len(source.lengths)) if source.episodes is None else np.asarray(source.episodes, np.int64)
    lengths = np.asarray(source.lengths, np.int64)[episodes]
    self.episode = np.repeat(episodes, lengths)
    self.step = np.concatenate([np.arange(n) for n in lengths]) if len(lengths) else np.zeros(0, np.int64)
    self._order, self._pos = np.zeros(0, np.int64), 0

  def __len__(self) -> int:
    return len(self.episode)

  def take(self, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    picks = []
    while count:
      if self._pos == len(self._order):
        self._order, self._pos = rng.permutation(len(self.episode)), 0
      n = min(count, len(self._order) - self._pos)
      picks.append(self._order[self._pos:self._pos + n])
      self._pos, count = self._pos + n, count - n
    index = np.concatenate(picks) if picks else np.zeros(0, np.int64)
    return self.episode[index], self.step[index]


class WindowLoader:
  """Infinite iterator of training-window batches (see the module docstring).

  Args:
    sources: one TaskSource per task; all must share the per-step key and trailing shapes.
    batch_size: the global batch; with `sharding`, each of jax.process_count() hosts loads its share.
    history: window length h.
    seed: fixes the sample stream and the jitter.
    task_weights: sampling probability per source (normalised); default uniform over tasks.
    jitter: RGB jitter for "images" (one draw per sample and camera, shared over the history). It
      runs on jax's default device, or on the mesh with `sharding`. On a CPU it is the bottleneck
      (~34 windows/s of 4 x 3 x 128^2 images on the 2-core dev machine, vs ~2,000 without).
    sharding: a jax.sharding.NamedSharding whose first array axis is the batch; then batches are
      global jax.Arrays built with jax.make_array_from_process_local_data, else numpy arrays.
    prefetch: batches assembled ahead by a background thread (0 = none); call close() when done.
  """

  def __init__(self, sources: Sequence[TaskSource], batch_size: int, history: int = 4, seed: int = 0,
               task_weights: Sequence[float] | None = None, jitter: JitterConfig | None = None,
               sharding: jax.sharding.Sharding | None = None, prefetch: int = 0):
    if not sources:
      raise ValueError("WindowLoader needs at least one TaskSource")
    if history < 1 or batch_size < 1:
      raise ValueError(f"history and batch_size must be >= 1, got {history} and {batch_size}")
    keys = {s.per_step_key for s in sources}
    tails = {tuple(s.per_step[s.per_step_key].shape[2:]) if s.per_step else () for s in sources}
    if len(keys) != 1 or len(tails) != 1:
      raise ValueError(f"all sources must share one per-step key and trailing shape, got {keys} and {tails}")
    self.per_step_key = keys.pop()
    if jitter is not None and self.per_step_key != "images":
      raise ValueError("RGB jitter applies to 'images' sources only; cached features cannot be jittered")
    self.sources, self.history, self.batch_size = list(sources), history, batch_size
    self._streams = [_Stream(s) for s in self.sources]
    empty = [s.name for s, st in zip(self.sources, self._streams) if not len(st)]
    if empty:
      raise ValueError(f"tasks {empty} have no episodes in this selection (split?); drop them or pick another split")
    weights = np.ones(len(sources)) if task_weights is None else np.asarray(task_weights, np.float64)
    if weights.shape != (len(sources),) or np.any(weights < 0) or weights.sum() <= 0:
      raise ValueError(f"task_weights must be {len(sources)} non-negative numbers with a positive sum, got "
                       f"{task_weights}")
    self._weights = weights / weights.sum()
    self.sharding = sharding
    process, processes = (jax.process_index(), jax.process_count()) if sharding is not None else (0, 1)
    if batch_size % processes:
      raise ValueError(f"batch_size {batch_size} must divide evenly over {processes} processes")
    self.local_batch = batch_size // processes
    self._rng = np.random.default_rng([seed, process])
    self._jitter_key = jax.random.fold_in(jax.random.PRNGKey(seed), process)
    self._jitter = None if jitter is None else jax.jit(functools.partial(rgb_jitter, config=jitter, shared_axes=(1,)))
    self._count = 0
    self._queue: queue.Queue | None = None
    if prefetch > 0:
      self._queue, self._stop = queue.Queue(maxsize=prefetch), threading.Event()
      self._thread = threading.Thread(target=self._produce, daemon=True)
      self._thread.start()

  def __iter__(self):
    return self

  def __next__(self) -> dict:
    host = self._next_host() if self._queue is None else self._from_queue()
    index, self._count = self._count, self._count + 1
    if self.sharding is not None:
      batch = {k: jax.make_array_from_process_local_data(self.sharding, v) for k, v in host.items()}
      if self._jitter is not None:
        batch["images"] = self._jitter(jax.random.fold_in(self._jitter_key, index), batch["images"])
      return batch
    if self._jitter is not None:  # on the default device (an accelerator if any), then back to numpy
      host["images"] = np.asarray(self._jitter(jax.random.fold_in(self._jitter_key, index), host["images"]))
    return host

  def _from_queue(self) -> dict:
    item = self._queue.get()
    if isinstance(item, BaseException):
      raise item
    return item

  def _produce(self) -> None:
    try:
      while not self._stop.is_set():
        batch = self._next_host()
        while not self._stop.is_set():
          try:
            self._queue.put(batch, timeout=0.1)
            break
          except queue.Full:
            continue
    except BaseException as e:  # handed to the consumer, which raises it
      self._queue.put(e)

  def close(self) -> None:
    """Stops the prefetch thread (if any)."""
    if self._queue is not None:
      self._stop.set()
      self._thread.join()

  def __enter__(self):
    return self

  def __exit__(self, *exc):
    self.close()

  def _next_host(self) -> dict:
    """One local batch of numpy arrays."""
    task_of_slot = self._rng.choice(len(self.sources), size=self.local_batch, p=self._weights)
    episode, step = np.zeros(self.local_batch, np.int64), np.zeros(self.local_batch, np.int64)
    for t, stream in enumerate(self._streams):
      slots = np.flatnonzero(task_of_slot == t)
      if len(slots):
        episode[slots], step[slots] = stream.take(self._rng, len(slots))
    return assemble_windows(self.sources, task_of_slot, episode, step, self.history)


def assemble_windows(sources: Sequence[TaskSource], source_of: np.ndarray, episode: np.ndarray, step: np.ndarray,
                     history: int, table_offsets: np.ndarray | None = None) -> dict:
  """The batch of windows ending at (sources[source_of[i]], episode[i], step[i]) for each row i (numpy).

  With `table_offsets` (where each source's [N, S] steps start in one concatenated per-step table), the
  per-step data is replaced by "table_rows" int32 [B, h] into that table (-1 before the episode start).
  """
  b, h = len(source_of), history
  first = sources[0]
  key = first.per_step_key
  out = {}
  if table_offsets is not None:
    out["table_rows"] = np.full((b, h), -1, np.int32)
  elif key is not None:
    per_step = first.per_step[key]
    out[key] = np.zeros((b, h) + tuple(per_step.shape[2:]), per_step.dtype)
  out.update({
      "tokens": np.zeros((b, first.tokens.shape[1]), np.int32),
      "padding_mask": np.zeros((b, first.padding_mask.shape[1]), np.float32),
      "proprio": np.zeros((b, h, first.proprio.shape[2]), np.float32),
      "prev_actions": np.zeros((b, h, first.actions.shape[2]), np.float32),
      "actions": np.zeros((b, h, first.actions.shape[2]), np.float32),
      "step_mask": np.zeros((b, h), np.float32),
      **{k: np.zeros(b, np.int32) for k in ("task_id", "variation", "episode", "step")},
  })
  offsets = np.arange(h) - (h - 1)
  for t in np.unique(source_of):
    source = sources[t]
    slots = np.flatnonzero(source_of == t)
    episodes, ends = episode[slots], step[slots]
    steps = ends[:, None] + offsets[None, :]           # [n, h], right-aligned on the window's last step
    valid = steps >= 0
    clipped, prev = np.maximum(steps, 0), np.maximum(steps - 1, 0)
    e = episodes[:, None]
    mask = valid.astype(np.float32)
    if table_offsets is not None:
      rows = table_offsets[t] + e * source.per_step[key].shape[1] + clipped
      out["table_rows"][slots] = np.where(valid, rows, -1)
    elif key is not None:
      data = _gather(source.per_step[key], e, clipped)
      data[~valid] = 0
      out[key][slots] = data
    out["proprio"][slots] = _gather(source.proprio, e, clipped) * mask[..., None]
    out["actions"][slots] = _gather(source.actions, e, clipped) * mask[..., None]
    out["prev_actions"][slots] = _gather(source.actions, e, prev) * (steps >= 1)[..., None]
    out["step_mask"][slots] = mask
    out["tokens"][slots] = np.asarray(source.tokens)[episodes]
    out["padding_mask"][slots] = np.asarray(source.padding_mask)[episodes]
    out["variation"][slots] = np.asarray(source.variation)[episodes]
    out["task_id"][slots] = source.task_id
    out["episode"][slots] = episodes
    out["step"][slots] = ends
  return out
