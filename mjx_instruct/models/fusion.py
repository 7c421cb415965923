"""The paper's fusion ablation: alternatives to InstructRL's joint image+text encoding.

Concat: run the M3AE encoder twice, once on the image alone and once on the text alone, and
  concatenate both multi-scale features -> [B, 2 * n * D].
FiLM: the same two passes kept per layer; at each chosen layer l the text feature t_l yields
  (gamma_l, beta_l) = Linear_l(t_l) and the vision feature becomes (1 + gamma_l) * v_l + beta_l;
  the modulated layers are concatenated -> [B, n * D]. The FiLM layers train with the policy (zero
  init: training starts from unmodulated vision features) while the encoder passes can stay frozen.

Shapes: B batch, n chosen layers, D encoder width.
"""

from __future__ import annotations

import flax.linen as nn
import jax
import jax.numpy as jnp

from mjx_instruct.models import m3ae as m3ae_lib
from mjx_instruct.models import transformer as tfm


def separate_layer_stacks(
    encoder_params: dict, images: jax.Array, tokens: jax.Array, padding_mask: jax.Array,
    *, config: m3ae_lib.M3AEConfig, selection: str = "all",
) -> tuple[jax.Array, jax.Array]:
  """Image-only and text-only encoder passes -> (vision [B, n, D], text [B, n, D]) pooled per layer."""
  layers = tfm.select_layers(config.depth, selection)
  encoder = m3ae_lib.M3AEEncoder(config)
  stack = lambda *inputs: encoder.apply(
      {"params": encoder_params}, *inputs, layers, method=m3ae_lib.M3AEEncoder.layer_stack)
  return stack(images, None, None), stack(None, tokens, padding_mask)


def concat_multiscale(
    encoder_params: dict, images: jax.Array, tokens: jax.Array, padding_mask: jax.Array,
    *, config: m3ae_lib.M3AEConfig, selection: str = "all",
) -> jax.Array:
  """Concat fusion -> float32 [B, 2 * n * D]: image-only features, then text-only features."""
  vision, text = separate_layer_stacks(encoder_params, images, tokens, padding_mask, config=config, selection=selection)
  return jnp.concatenate([vision.reshape(vision.shape[0], -1), text.reshape(text.shape[0], -1)], axis=-1)


class FiLM(nn.Module):
  """vision [B, n, D], text [B, n, D] -> float32 [B, n * D]; one Linear(D -> 2D) per layer."""

  num_layers: int
  width: int

  @nn.compact
  def __call__(self, vision: jax.Array, text: jax.Array) -> jax.Array:
    kernel = self.param("kernel", nn.initializers.zeros, (self.num_layers, self.width, 2 * self.width))
    bias = self.param("bias", nn.initializers.zeros, (self.num_layers, 2 * self.width))
    gamma, beta = jnp.split(jnp.einsum("bnd,nde->bne", text, kernel) + bias, 2, axis=-1)
    return ((1.0 + gamma) * vision + beta).reshape(vision.shape[0], -1)


def init_film(rng: jax.Array, num_layers: int, width: int) -> dict:
  zeros = jnp.zeros((1, num_layers, width))
  return FiLM(num_layers, width).init(rng, zeros, zeros)["params"]


def film_multiscale(
    film_params: dict, encoder_params: dict, images: jax.Array, tokens: jax.Array, padding_mask: jax.Array,
    *, config: m3ae_lib.M3AEConfig, selection: str = "all",
) -> jax.Array:
  """FiLM fusion -> float32 [B, n * D]."""
  vision, text = separate_layer_stacks(encoder_params, images, tokens, padding_mask, config=config, selection=selection)
  return FiLM(vision.shape[1], config.width).apply({"params": film_params}, vision, text)
