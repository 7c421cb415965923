"""RGB jitter for behaviour cloning (the paper applies "jitter over the RGB images").

Each image gets its own random brightness, contrast and saturation factors in [1 - s, 1 + s]
(s = strength), applied in float and rounded back to uint8 so the encoder sees what a camera could
have produced. Geometry is untouched: the action targets are world coordinates tied to the pixels.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

_LUMA = jnp.array([0.299, 0.587, 0.114], jnp.float32)


def rgb_jitter(rng: jax.Array, images: jax.Array, strength: float) -> jax.Array:
  """uint8 [..., H, W, 3] -> uint8 of the same shape; strength 0 returns the input unchanged."""
  if strength <= 0:
    return images
  batch_shape = images.shape[:-3]
  factors = jax.random.uniform(rng, batch_shape + (3, 1, 1, 1), minval=1 - strength, maxval=1 + strength)
  brightness, contrast, saturation = (factors[..., i, :, :, :] for i in range(3))
  x = images.astype(jnp.float32) * brightness
  mean = jnp.mean(x, axis=(-3, -2, -1), keepdims=True)
  x = (x - mean) * contrast + mean
  gray = jnp.sum(x * _LUMA, axis=-1, keepdims=True)
  x = (x - gray) * saturation + gray
  return jnp.clip(jnp.round(x), 0, 255).astype(jnp.uint8)
