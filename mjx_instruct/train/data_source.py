"""Training batches as a pure function of (seed, step), from demonstrations held as per-step arrays.

Demonstrations are stored step-major: episode e owns steps [start[e], start[e] + length[e]) of every
per-step array. A training example is a window ending at one step t of one episode: the last
h = policy.context steps t-h+1..t, right-aligned (slot h-1 = step t), slots before the episode start
padded with zeros and step_mask 0; prev_actions[t] = actions[t-1], zeros at an episode's first step.
Evaluation builds exactly the same windows online (mjx_instruct/eval).

Order: global example p = step * B + i belongs to epoch p // W (W windows); each epoch is a
permutation of all windows drawn from (seed, epoch). Any process computes any rows of any step
without state, which makes resumed runs identical to uninterrupted ones and lets each host load
only its own rows.

Batch keys (numpy): images uint8 [B,h,K,H,W,3] or features float32 [B,h,K,F], tokens int32 [B,L],
padding_mask float32 [B,L], proprio float32 [B,h,4], prev_actions/actions float32 [B,h,8],
step_mask float32 [B,h], task_id/variation/episode/step int32 [B].
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np


@dataclasses.dataclass(frozen=True)
class StepArrays:
  """Demonstrations, step-major. S steps, E episodes, K cameras, L tokens.

  images uint8 [S,K,H,W,3] (or None once replaced by features float32 [S,K,F]), proprio float32 [S,4],
  actions float32 [S,8]; per episode: start/length int64 [E], tokens int32 [E,L], padding_mask
  float32 [E,L], task_id/variation int32 [E] (plus paraphrase int32 [E]: which instruction text).
  """

  proprio: np.ndarray
  actions: np.ndarray
  start: np.ndarray
  length: np.ndarray
  tokens: np.ndarray
  padding_mask: np.ndarray
  task_id: np.ndarray
  variation: np.ndarray
  paraphrase: np.ndarray
  images: np.ndarray | None = None
  features: np.ndarray | None = None

  def __post_init__(self):
    if (self.images is None) == (self.features is None):
      raise ValueError("StepArrays needs exactly one of images or features as the per-step source")
    steps = self.proprio.shape[0]
    if int(np.sum(self.length)) != steps or np.any(self.start != np.concatenate([[0], np.cumsum(self.length)[:-1]])):
      raise ValueError(f"episode start/length do not tile the {steps} steps")

  @property
  def num_episodes(self) -> int:
    return len(self.start)

  def step_tokens(self) -> tuple[np.ndarray, np.ndarray]:
    """Per-step instruction: tokens int32 [S,L], padding float32 [S,L] (for encoding every step)."""
    episode_of_step = np.repeat(np.arange(self.num_episodes), self.length)
    return self.tokens[episode_of_step], self.padding_mask[episode_of_step]

  def select(self, episodes: np.ndarray) -> "StepArrays":
    """The listed episodes only, re-tiled."""
    episodes = np.asarray(episodes, np.int64)
    steps = np.concatenate([np.arange(self.start[e], self.start[e] + self.length[e]) for e in episodes]) \
        if len(episodes) else np.zeros(0, np.int64)
    length = self.length[episodes]
    per_step = lambda x: None if x is None else x[steps]
    return StepArrays(
        proprio=self.proprio[steps], actions=self.actions[steps],
        start=np.concatenate([[0], np.cumsum(length)[:-1]]).astype(np.int64) if len(length) else length,
        length=length, tokens=self.tokens[episodes], padding_mask=self.padding_mask[episodes],
        task_id=self.task_id[episodes], variation=self.variation[episodes], paraphrase=self.paraphrase[episodes],
        images=per_step(self.images), features=per_step(self.features))

  def with_features(self, features: np.ndarray) -> "StepArrays":
    if features.shape[0] != self.proprio.shape[0]:
      raise ValueError(f"features cover {features.shape[0]} steps, the demonstrations {self.proprio.shape[0]}")
    return dataclasses.replace(self, images=None, features=features)


class WindowedData:
  """Right-aligned windows of `context` steps over StepArrays, batched as a pure function of (seed, step)."""

  def __init__(self, arrays: StepArrays, context: int, global_batch: int, seed: int):
    if arrays.num_episodes == 0:
      raise ValueError("no demonstrations to train on")
    self.arrays, self.context, self.global_batch, self.seed = arrays, context, global_batch, seed
    self.window_episode = np.repeat(np.arange(arrays.num_episodes), arrays.length)
    self.window_step = np.concatenate([np.arange(n) for n in arrays.length])
    self.num_windows = len(self.window_episode)

  @functools.lru_cache(maxsize=4)
  def _permutation(self, epoch: int) -> np.ndarray:
    return np.random.default_rng([self.seed, epoch]).permutation(self.num_windows)

  def window_ids(self, step: int, rows: slice) -> np.ndarray:
    positions = step * self.global_batch + np.arange(self.global_batch)[rows]
    epochs, offsets = np.divmod(positions, self.num_windows)
    return np.asarray([self._permutation(int(e))[o] for e, o in zip(epochs, offsets)], np.int64)

  def batch(self, step: int, rows: slice = slice(None)) -> dict[str, np.ndarray]:
    """The given rows of global batch `step`."""
    return self.windows(self.window_ids(step, rows))

  def windows(self, ids: np.ndarray) -> dict[str, np.ndarray]:
    a, h = self.arrays, self.context
    episode, t = self.window_episode[ids], self.window_step[ids]
    offsets = np.arange(-h + 1, 1)
    rel = t[:, None] + offsets[None, :]                      # [B, h] step within episode, < 0 = padding
    valid = rel >= 0
    absolute = a.start[episode][:, None] + np.maximum(rel, 0)
    mask = valid.astype(np.float32)

    def gather(x):
      out = x[absolute]
      return out * mask.reshape(mask.shape + (1,) * (out.ndim - 2)).astype(out.dtype)

    actions = gather(a.actions)
    prev_valid = (rel >= 1)[..., None]
    prev = np.where(prev_valid, a.actions[np.maximum(absolute - 1, 0)], 0.0).astype(np.float32)
    batch = {
        "tokens": a.tokens[episode], "padding_mask": a.padding_mask[episode],
        "proprio": gather(a.proprio), "prev_actions": prev, "actions": actions, "step_mask": mask,
        "task_id": a.task_id[episode], "variation": a.variation[episode],
        "episode": episode.astype(np.int32), "step": t.astype(np.int32),
    }
    if a.features is not None:
      batch["features"] = gather(a.features).astype(np.float32)
    else:
      batch["images"] = gather(a.images)
    return batch

  def sequential_batches(self, batch_size: int):
    """Every window once, in order, in batches of batch_size; the last is padded with all-masked rows."""
    for begin in range(0, self.num_windows, batch_size):
      ids = np.arange(begin, min(begin + batch_size, self.num_windows))
      batch = self.windows(np.concatenate([ids, np.zeros(batch_size - len(ids), np.int64)]))
      batch["step_mask"][len(ids):] = 0.0
      yield batch


def synthetic_arrays(episodes: int, steps_per_episode: int, cameras: int, image_size: int | None = None,
                     feature_dim: int | None = None, text_length: int = 16, seed: int = 0) -> StepArrays:
  """Random demonstrations of the right shapes (benchmarks and tests): images when image_size is
  given, else features of feature_dim. Actions are a fixed function of proprio, so the loss can fall."""
  rng = np.random.default_rng(seed)
  steps = episodes * steps_per_episode
  proprio = rng.uniform(size=(steps, 4)).astype(np.float32)
  actions = np.concatenate([proprio[:, :3], np.tile([1.0, 0, 0, 0], (steps, 1)), proprio[:, 3:]], 1).astype(np.float32)
  length = np.full(episodes, steps_per_episode, np.int64)
  tokens = rng.integers(1000, 2000, size=(episodes, text_length)).astype(np.int32)
  per_step = {}
  if image_size is not None:
    per_step["images"] = rng.integers(0, 256, size=(steps, cameras, image_size, image_size, 3), dtype=np.uint8)
  else:
    per_step["features"] = rng.normal(size=(steps, cameras, feature_dim)).astype(np.float32)
  return StepArrays(proprio=proprio, actions=actions, start=np.arange(episodes, dtype=np.int64) * steps_per_episode,
                    length=length, tokens=tokens, padding_mask=np.zeros((episodes, text_length), np.float32),
                    task_id=np.zeros(episodes, np.int32), variation=np.arange(episodes, dtype=np.int32) % 4,
                    paraphrase=np.zeros(episodes, np.int32), **per_step)
