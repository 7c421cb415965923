"""RGB jitter, the paper's image augmentation ("jitter over the RGB images"), as a pure JAX function.

Jit-able and device-agnostic: the loader applies it on the host CPU, the training step may call it
on the accelerator instead. The paper gives no magnitudes; ours are torchvision-ColorJitter-like.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

_LUMA = (0.299, 0.587, 0.114)  # ITU-R 601 grey, as torchvision's rgb_to_grayscale


@dataclasses.dataclass(frozen=True)
class JitterConfig:
  """Each factor is drawn uniformly from [1 - x, 1 + x]; 0 disables that jitter."""
  brightness: float = 0.2
  contrast: float = 0.2
  saturation: float = 0.2

  def __post_init__(self):
    for name in ("brightness", "contrast", "saturation"):
      if not 0.0 <= getattr(self, name) < 1.0:
        raise ValueError(f"jitter {name} must be in [0, 1), got {getattr(self, name)}")


def rgb_jitter(rng: jax.Array, images: jax.Array, config: JitterConfig = JitterConfig(),
               shared_axes: tuple[int, ...] = ()) -> jax.Array:
  """Random brightness, contrast and saturation per image, uint8 in -> uint8 out, same shape [..., H, W, 3].

  One set of factors per image, i.e. per index of images.shape[:-3], except along `shared_axes`
  (e.g. (1,) for [B, h, K, H, W, 3] windows: a camera keeps its jitter across the history, as a
  lighting change would). All-zero padding frames stay zero.
  """
  if images.dtype != jnp.uint8 or images.ndim < 3 or images.shape[-1] != 3:
    raise ValueError(f"rgb_jitter needs uint8 images [..., H, W, 3], got {images.dtype} {images.shape}")
  lead = images.shape[:-3]
  if any(not 0 <= a < len(lead) for a in shared_axes):
    raise ValueError(f"shared_axes {shared_axes} must index the leading axes {lead}")
  factor_shape = tuple(1 if i in shared_axes else n for i, n in enumerate(lead)) + (1, 1, 1)
  keys = jax.random.split(rng, 3)

  def factor(key, amount):
    return jax.random.uniform(key, factor_shape, minval=1.0 - amount, maxval=1.0 + amount)

  x = images.astype(jnp.float32) / 255.0
  grey = lambda v: jnp.sum(v * jnp.asarray(_LUMA), axis=-1, keepdims=True)
  x = jnp.clip(x * factor(keys[0], config.brightness), 0.0, 1.0)
  mean = jnp.mean(grey(x), axis=(-3, -2), keepdims=True)
  x = jnp.clip((x - mean) * factor(keys[1], config.contrast) + mean, 0.0, 1.0)
  g = grey(x)
  x = jnp.clip((x - g) * factor(keys[2], config.saturation) + g, 0.0, 1.0)
  return jnp.round(x * 255.0).astype(jnp.uint8)
