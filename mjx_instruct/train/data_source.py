"""Training batches as a pure function of (seed, step) over the data stage's TaskSources.

The data stage (mjx_instruct/data/loader.py) describes each task's demonstrations as a TaskSource:
episode-major arrays [N, S, ...] (images memory-mapped, or cached features), lengths, instruction
tokens, and the episodes of one split. Its WindowLoader is a stateful stream; training needs the
batch of step s to depend on (seed, s) only, so that a run resumed from a checkpoint at step s
continues with exactly the batches an uninterrupted run would have seen, and so that every host can
build its own rows of any step. WindowSampler provides that over the same sources and the same
window convention:

  the window of step t of an episode covers steps t-h+1..t, right-aligned (slot h-1 = step t);
  slots before the episode start are zero with step_mask 0; prev_actions[t] = actions[t-1], zeros
  at the episode's first step. Evaluation builds the same windows online (mjx_instruct/eval).

Order: global example p = step * B + i lies in epoch p // W (W = windows of all sources); each epoch
is a permutation of all windows drawn from (seed, epoch), so tasks are weighted by their windows.
Batch keys: as the data stage's loader (images or features, tokens, padding_mask, proprio,
prev_actions, actions, step_mask, task_id, variation, episode, step).
"""

from __future__ import annotations

import functools
from collections.abc import Iterator, Sequence

import numpy as np

from mjx_instruct.data.loader import TaskSource, assemble_windows


class WindowSampler:
  """Right-aligned windows of `context` steps over TaskSources; batch(step, rows) is pure in (seed, step)."""

  def __init__(self, sources: Sequence[TaskSource], context: int, global_batch: int, seed: int):
    if not sources:
      raise ValueError("no task sources to train on")
    keys = {s.per_step_key for s in sources}
    if len(keys) != 1:
      raise ValueError(f"all sources must share one per-step key, got {sorted(keys)}")
    self.per_step_key = keys.pop()
    self.sources, self.context, self.global_batch, self.seed = list(sources), context, global_batch, seed
    source_ids, episodes, steps = [], [], []
    for i, s in enumerate(self.sources):
      chosen = np.arange(len(s.lengths)) if s.episodes is None else np.asarray(s.episodes, np.int64)
      lengths = np.asarray(s.lengths, np.int64)[chosen]
      source_ids.append(np.full(int(lengths.sum()), i, np.int64))
      episodes.append(np.repeat(chosen, lengths))
      steps.append(np.concatenate([np.arange(n) for n in lengths]) if len(lengths) else np.zeros(0, np.int64))
    # Where each source's [N, S] steps start in feature_table()'s rows.
    sizes = [int(np.prod(s.per_step[self.per_step_key].shape[:2])) for s in self.sources]
    self.table_offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    self.window_source = np.concatenate(source_ids)
    self.window_episode = np.concatenate(episodes)
    self.window_step = np.concatenate(steps)
    self.num_windows = len(self.window_step)
    if self.num_windows == 0:
      raise ValueError("the selected episodes hold no steps (empty split?); pick other tasks or another split")

  @functools.lru_cache(maxsize=4)
  def _permutation(self, epoch: int) -> np.ndarray:
    return np.random.default_rng([self.seed, epoch]).permutation(self.num_windows)

  def window_ids(self, step: int, rows: slice = slice(None)) -> np.ndarray:
    positions = step * self.global_batch + np.arange(self.global_batch)[rows]
    epochs, offsets = np.divmod(positions, self.num_windows)
    return np.asarray([self._permutation(int(e))[o] for e, o in zip(epochs, offsets)], np.int64)

  def batch(self, step: int, rows: slice = slice(None), table_rows: bool = False) -> dict[str, np.ndarray]:
    """The given rows of global batch `step` (numpy); see windows() for table_rows."""
    return self.windows(self.window_ids(step, rows), table_rows)

  def feature_table(self) -> np.ndarray:
    """Every source's per-step array as one table [sum of N * S, ...] (e.g. cached features [R, K, F]),
    for batches that carry rows into it instead of the data (windows(..., table_rows=True))."""
    return np.concatenate([np.asarray(s.per_step[self.per_step_key]).reshape(
        (-1,) + tuple(s.per_step[self.per_step_key].shape[2:])) for s in self.sources])

  def windows(self, ids: np.ndarray, table_rows: bool = False) -> dict[str, np.ndarray]:
    """Windows `ids`. table_rows: instead of the per-step data, "table_rows" int32 [B, T] into
    feature_table() (-1 before the episode start), so the data can stay on the device."""
    return assemble_windows(self.sources, self.window_source[ids], self.window_episode[ids], self.window_step[ids],
                            self.context, self.table_offsets if table_rows else None)

  def sequential_batches(self, batch_size: int, table_rows: bool = False) -> Iterator[dict[str, np.ndarray]]:
    """Every window once, in order, batch_size at a time; the last batch is padded with all-masked rows."""
    for begin in range(0, self.num_windows, batch_size):
      ids = np.arange(begin, min(begin + batch_size, self.num_windows))
      batch = self.windows(np.concatenate([ids, np.zeros(batch_size - len(ids), np.int64)]), table_rows)
      batch["step_mask"][len(ids):] = 0.0
      yield batch


def synthetic_sources(tasks: int, episodes: int, steps: int, cameras: int, image_size: int | None = None,
                      feature_dim: int | None = None, text_length: int = 16, seed: int = 0) -> list[TaskSource]:
  """Random demonstrations of the right shapes (benchmarks, tests): images when image_size is given,
  else features of feature_dim. Episode lengths vary in 1..steps; targets are a fixed function of
  proprio, so the loss can fall."""
  rng = np.random.default_rng(seed)
  out = []
  for t in range(tasks):
    proprio = rng.uniform(size=(episodes, steps, 4)).astype(np.float32)
    actions = np.concatenate([proprio[..., :3], np.broadcast_to(np.float32([1, 0, 0, 0]), (episodes, steps, 4)),
                              proprio[..., 3:]], axis=-1).astype(np.float32)
    if image_size is not None:
      per_step = {"images": rng.integers(0, 256, (episodes, steps, cameras, image_size, image_size, 3), np.uint8)}
    else:
      per_step = {"features": rng.normal(size=(episodes, steps, cameras, feature_dim)).astype(np.float32)}
    out.append(TaskSource(
        name=f"synthetic{t}", task_id=t, per_step=per_step, proprio=proprio, actions=actions,
        lengths=rng.integers(1, steps + 1, episodes).astype(np.int32),
        tokens=rng.integers(1000, 2000, (episodes, text_length)).astype(np.int32),
        padding_mask=np.zeros((episodes, text_length), np.float32),
        variation=(np.arange(episodes) % 4).astype(np.int32)))
  return out
