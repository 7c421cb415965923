"""Frozen-encoder features, computed once per (encoder, dataset) and reused.

A frozen encoder maps each stored step (K camera images + the episode's instruction) to [K, F]
features that never change during training, so policy training reads them instead of images
(the encoder then costs nothing per step). Features are computed by one jitted, batch-sharded
function over the process's local devices, kept in memory, and optionally saved as
<cache_dir>/<key>.npy where key hashes the encoder config, its parameters and the inputs.
"""

from __future__ import annotations

import hashlib
import json
import os

import jax
import numpy as np
from jax.sharding import Mesh

from mjx_instruct.train import config as config_lib
from mjx_instruct.train import parallel
from mjx_instruct.train.model import BCModel


def _hash_arrays(hasher, arrays) -> None:
  for x in arrays:
    x = np.ascontiguousarray(x)
    hasher.update(f"{x.dtype}{x.shape}".encode())
    hasher.update(memoryview(x).cast("B"))


def cache_key(model: BCModel, encoder_params: dict, images: np.ndarray, tokens: np.ndarray,
              padding_mask: np.ndarray) -> str:
  hasher = hashlib.blake2b(digest_size=16)
  encoder_config = config_lib.to_dict(model.config.encoder)
  hasher.update(json.dumps({"encoder": encoder_config, "dtype": model.config.compute_dtype}, sort_keys=True).encode())
  _hash_arrays(hasher, [np.asarray(x) for x in jax.tree.leaves(jax.device_get(encoder_params))])
  _hash_arrays(hasher, [images, tokens, padding_mask])
  return hasher.hexdigest()


def encode_steps(model: BCModel, encoder_params: dict, images: np.ndarray, tokens: np.ndarray,
                 padding_mask: np.ndarray, batch_size: int = 256, mesh: Mesh | None = None) -> np.ndarray:
  """images uint8 [S,K,H,W,3], tokens int32 [S,L], padding_mask [S,L] -> float32 [S,K,F]."""
  mesh = mesh or Mesh(np.asarray(jax.local_devices()), (parallel.DATA_AXIS,))
  devices = mesh.devices.size
  batch_size = max(devices, batch_size // devices * devices)
  sharded, replicated = parallel.batch_sharding(mesh), parallel.replicated(mesh)
  encode = jax.jit(lambda p, im, tok, pad: model.features(p, im[:, None], tok, pad)[:, 0],
                   in_shardings=(replicated, sharded, sharded, sharded), out_shardings=sharded)
  params = jax.device_put(encoder_params, replicated)
  steps = images.shape[0]
  out = np.zeros((steps, images.shape[1], model.feature_dim), np.float32)
  for begin in range(0, steps, batch_size):
    end = min(begin + batch_size, steps)
    pad = batch_size - (end - begin)
    chunk = [np.concatenate([x[begin:end], np.zeros((pad,) + x.shape[1:], x.dtype)]) for x in
             (images, tokens, padding_mask)]
    out[begin:end] = np.asarray(encode(params, *chunk))[:end - begin]
  if not np.all(np.isfinite(out)):
    raise FloatingPointError("the frozen encoder produced non-finite features; check the encoder checkpoint")
  return out


def cached_features(model: BCModel, encoder_params: dict, images: np.ndarray, tokens: np.ndarray,
                    padding_mask: np.ndarray, cache_dir: str | None, log=print) -> np.ndarray:
  """encode_steps, read from / written to cache_dir when given (the file is written atomically)."""
  path = None
  if cache_dir:
    path = os.path.join(cache_dir, cache_key(model, encoder_params, images, tokens, padding_mask) + ".npy")
    if os.path.exists(path):
      log(f"features: reusing {path}")
      return np.load(path)
  features = encode_steps(model, encoder_params, images, tokens, padding_mask)
  if path:
    os.makedirs(cache_dir, exist_ok=True)
    tmp = f"{path}.tmp{os.getpid()}.npy"
    np.save(tmp, features)
    os.replace(tmp, path)
    log(f"features: cached {features.shape} in {path}")
  return features
