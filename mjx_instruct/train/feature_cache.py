"""Frozen-encoder features, computed once per (encoder, task's demonstrations) and reused.

A frozen encoder maps each stored step (K camera images + the episode's instruction) to [K, F]
features that never change during training, so policy training reads them instead of images (the
encoder then costs nothing per step). Features of every valid step of a task are computed by one
jitted, batch-sharded function over the process's local devices, kept in memory as [N, S, K, F]
(padding steps zero, like the stored images), and optionally saved as <cache_dir>/<key>.npy, where
key hashes the encoder config, its parameters and the inputs.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence

import jax
import numpy as np
from jax.sharding import Mesh

from mjx_instruct.data.loader import TaskSource
from mjx_instruct.train import config as config_lib
from mjx_instruct.train import parallel
from mjx_instruct.train.model import BCModel

_BLOCK_EPISODES = 64  # episodes read from the (memory-mapped) images at a time


def _hash_array(hasher, x: np.ndarray) -> None:
  x = np.ascontiguousarray(x)
  hasher.update(f"{x.dtype}{x.shape}".encode())
  hasher.update(memoryview(x).cast("B"))


def _episode_blocks(source: TaskSource):
  n, steps = source.actions.shape[:2]
  images = source.per_step["images"]
  for begin in range(0, n, _BLOCK_EPISODES):
    episodes = np.arange(begin, min(begin + _BLOCK_EPISODES, n))
    if hasattr(images, "gather"):
      yield episodes, images.gather(episodes[:, None], np.arange(steps)[None, :])
    else:
      yield episodes, np.asarray(images[begin:episodes[-1] + 1])


def cache_key(model: BCModel, encoder_params: dict, source: TaskSource) -> str:
  hasher = hashlib.blake2b(digest_size=16)
  meta = {"encoder": config_lib.to_dict(model.config.encoder), "dtype": model.config.compute_dtype,
          "image_size": model.image_size}
  hasher.update(json.dumps(meta, sort_keys=True).encode())
  for leaf in jax.tree.leaves(jax.device_get(encoder_params)):
    _hash_array(hasher, np.asarray(leaf))
  for x in (source.tokens, source.padding_mask, source.lengths):
    _hash_array(hasher, np.asarray(x))
  for _, block in _episode_blocks(source):
    _hash_array(hasher, block)
  return hasher.hexdigest()


class StepEncoder:
  """Jitted, sharded encoding of single steps: images uint8 [n,K,H,W,3] + tokens [n,L] -> [n,K,F]."""

  def __init__(self, model: BCModel, encoder_params: dict, batch_size: int = 256, mesh: Mesh | None = None):
    mesh = mesh or Mesh(np.asarray(jax.local_devices()), (parallel.DATA_AXIS,))
    devices = mesh.devices.size
    self.batch_size = max(devices, batch_size // devices * devices)
    self.feature_dim = model.feature_dim
    sharded, replicated = parallel.batch_sharding(mesh), parallel.replicated(mesh)
    self._encode = jax.jit(lambda p, im, tok, pad: model.features(p, im[:, None], tok, pad)[:, 0],
                           in_shardings=(replicated, sharded, sharded, sharded), out_shardings=sharded)
    self._params = jax.device_put(encoder_params, replicated)

  def __call__(self, images: np.ndarray, tokens: np.ndarray, padding_mask: np.ndarray) -> np.ndarray:
    n, b = images.shape[0], self.batch_size
    out = np.zeros((n, images.shape[1], self.feature_dim), np.float32)
    for begin in range(0, n, b):
      end = min(begin + b, n)
      chunk = [np.concatenate([x[begin:end], np.zeros((b - (end - begin),) + x.shape[1:], x.dtype)])
               for x in (images, tokens, padding_mask)]
      out[begin:end] = np.asarray(self._encode(self._params, *chunk))[:end - begin]
    return out


def encode_source(encoder: StepEncoder, source: TaskSource) -> np.ndarray:
  """float32 [N, S, K, F] features of every valid step of every episode (zeros past each length)."""
  n, steps = source.actions.shape[:2]
  lengths = np.asarray(source.lengths)
  tokens, padding = np.asarray(source.tokens), np.asarray(source.padding_mask)
  cameras = source.per_step["images"].shape[2]
  out = np.zeros((n, steps, cameras, encoder.feature_dim), np.float32)
  for episodes, block in _episode_blocks(source):
    valid = np.arange(steps)[None, :] < lengths[episodes][:, None]     # [b, S]
    e, s = np.nonzero(valid)
    rows = episodes[e]
    out[rows, s] = encoder(block[e, s], tokens[rows], padding[rows])
  if not np.all(np.isfinite(out)):
    raise FloatingPointError(f"task {source.name!r}: the frozen encoder produced non-finite features; "
                             "check the encoder checkpoint")
  return out


def with_cached_features(model: BCModel, encoder_params: dict, source_lists: Sequence[Sequence[TaskSource]],
                         cache_dir: str | None, log=print) -> list[list[TaskSource]]:
  """The same source lists with images replaced by features. Sources with the same content (the
  train and validation splits of one task read the same arrays) are encoded once."""
  encoder = StepEncoder(model, encoder_params)
  done: dict[str, np.ndarray] = {}
  out = []
  for sources in source_lists:
    converted = []
    for source in sources:
      key = f"{source.name}-{cache_key(model, encoder_params, source)}"
      if key not in done:
        done[key] = _load_or_encode(encoder, source, key, cache_dir, log)
      converted.append(source.replace(per_step={"features": done[key]}))
    out.append(converted)
  return out


def _load_or_encode(encoder: StepEncoder, source: TaskSource, key: str, cache_dir: str | None, log) -> np.ndarray:
  path = os.path.join(cache_dir, f"{key}.npy") if cache_dir else None
  if path and os.path.exists(path):
    log(f"features: reusing {path}")
    return np.load(path)
  features = encode_source(encoder, source)
  if path:
    os.makedirs(cache_dir, exist_ok=True)
    tmp = f"{path}.tmp{os.getpid()}.npy"
    np.save(tmp, features)
    os.replace(tmp, path)
    log(f"features: {source.name} {features.shape} cached in {path}")
  return features
