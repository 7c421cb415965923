"""Shared transformer pieces: pre-LN ViT blocks, fixed sin-cos positions, image patches, pooling.

The layout follows the M3AE reference design so its checkpoints map one-to-one onto these modules:
one qkv Dense whose output splits as [3, heads, head_dim], tanh-approximated GELU MLP with ratio 4,
LayerNorm eps 1e-6, sin-cos positions with the sin half first, and for 2-D grids the first half of the
channels encoding the column and the second half the row.

Shapes: B batch, N sequence, D width, H heads.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

LAYER_NORM_EPS = 1e-6

# M3AE's CC12M image statistics; its checkpoints expect inputs normalised this way.
CC12M_MEAN = (0.5762, 0.5503, 0.5213)
CC12M_STD = (0.3207, 0.3169, 0.3307)


def sincos_1d(dim: int, positions: np.ndarray) -> np.ndarray:
  """Fixed sin-cos embedding of scalar positions: [M] -> [M, dim], sin half then cos half."""
  if dim % 2:
    raise ValueError(f"sin-cos embedding needs an even width, got {dim}")
  omega = 1.0 / 10000 ** (np.arange(dim // 2, dtype=np.float64) / (dim / 2))
  angles = np.asarray(positions, np.float64).reshape(-1)[:, None] * omega[None, :]
  return np.concatenate([np.sin(angles), np.cos(angles)], axis=1).astype(np.float32)


def sincos_positions_1d(dim: int, length: int) -> np.ndarray:
  """[length, dim] positions for a token sequence."""
  return sincos_1d(dim, np.arange(length))


def sincos_positions_2d(dim: int, rows: int, cols: int) -> np.ndarray:
  """[rows * cols, dim] positions for a row-major patch grid; channels [:dim/2] encode the column."""
  if dim % 4:
    raise ValueError(f"2-D sin-cos embedding needs a width divisible by 4, got {dim}")
  row, col = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
  return np.concatenate([sincos_1d(dim // 2, col), sincos_1d(dim // 2, row)], axis=1)


def normalize_images(images: jax.Array, mean: Sequence[float], std: Sequence[float]) -> jax.Array:
  """uint8 [..., H, W, 3] in 0..255 (or floats already in [0, 1]) -> float32 normalised per channel."""
  x = images.astype(jnp.float32)
  if images.dtype == jnp.uint8:
    x = x / 255.0
  return (x - jnp.asarray(mean, jnp.float32)) / jnp.asarray(std, jnp.float32)


def patchify(images: jax.Array, patch_size: int) -> jax.Array:
  """[B, H, W, C] -> [B, (H/p) * (W/p), p * p * C], patches row-major, pixels flattened (row, col, C)."""
  batch, height, width, channels = images.shape
  if height % patch_size or width % patch_size:
    raise ValueError(f"image {height}x{width} is not divisible by patch size {patch_size}")
  rows, cols = height // patch_size, width // patch_size
  x = images.reshape(batch, rows, patch_size, cols, patch_size, channels)
  x = x.transpose(0, 1, 3, 2, 4, 5)
  return x.reshape(batch, rows * cols, patch_size * patch_size * channels)


def unpatchify(patches: jax.Array, patch_size: int, rows: int, cols: int) -> jax.Array:
  """Inverse of patchify: [B, rows * cols, p * p * C] -> [B, rows * p, cols * p, C]."""
  batch = patches.shape[0]
  x = patches.reshape(batch, rows, cols, patch_size, patch_size, -1)
  return x.transpose(0, 1, 3, 2, 4, 5).reshape(batch, rows * patch_size, cols * patch_size, -1)


def key_mask_from_padding(padding_mask: jax.Array) -> jax.Array:
  """padding [B, N] (1 = padding) -> bool [B, 1, 1, N]: which keys each query may attend to."""
  return (padding_mask < 0.5)[:, None, None, :]


def masked_mean(x: jax.Array, padding_mask: jax.Array) -> jax.Array:
  """Mean over the sequence of [B, N, D] excluding padded positions -> float32 [B, D]."""
  weights = (padding_mask < 0.5).astype(jnp.float32)[..., None]
  total = jnp.sum(x.astype(jnp.float32) * weights, axis=-2)
  return total / jnp.maximum(jnp.sum(weights, axis=-2), 1.0)


def unit_vectors(x: jax.Array) -> jax.Array:
  """x / ||x|| along the last axis (floored, so a zero vector stays finite)."""
  return x / jnp.maximum(jnp.linalg.norm(x, axis=-1, keepdims=True), 1e-6)


LOG_LOGIT_SCALE_INIT = float(np.log(1 / 0.07))  # CLIP's learnable temperature starts at 1/0.07


def capped_logit_scale(log_scale: jax.Array) -> jax.Array:
  """exp(log_scale), capped at 100 as CLIP does, so the logits cannot blow up."""
  return jnp.minimum(jnp.exp(log_scale), 100.0)


def global_norm(tree) -> jax.Array:
  """L2 norm over every leaf of a pytree (optax renamed its helper across versions)."""
  return jnp.sqrt(sum(jnp.sum(jnp.square(x.astype(jnp.float32))) for x in jax.tree.leaves(tree)))


def select_layers(depth: int, selection: str) -> tuple[int, ...]:
  """Which blocks' outputs form the multi-scale feature (the paper's feature-selection ablation).

  selection: "all", "last", "second_to_last", "first:K" or "last:K" (K consecutive blocks).
  """
  if selection == "all":
    return tuple(range(depth))
  if selection == "last":
    return (depth - 1,)
  if selection == "second_to_last":
    if depth < 2:
      raise ValueError("second_to_last needs at least two blocks")
    return (depth - 2,)
  match = re.fullmatch(r"(first|last):(\d+)", selection)
  if match is None:
    raise ValueError(f"unknown feature selection {selection!r}; use all, last, second_to_last, first:K, last:K")
  count = int(match.group(2))
  if not 1 <= count <= depth:
    raise ValueError(f"{selection!r} asks for {count} of {depth} blocks")
  return tuple(range(count)) if match.group(1) == "first" else tuple(range(depth - count, depth))


def pooled_layers(hidden: Sequence[jax.Array], padding_mask: jax.Array, layers: Sequence[int]) -> jax.Array:
  """Mean-pools the chosen blocks' outputs (each [B, N, D]) and concatenates -> float32 [B, len(layers) * D]."""
  return jnp.concatenate([masked_mean(hidden[i], padding_mask) for i in layers], axis=-1)


def grid_pooled_layers(hidden: Sequence[jax.Array], layers: Sequence[int], rows: int, cells: int) -> jax.Array:
  """Each chosen block's patch outputs averaged over a cells x cells layout of the image, concatenated.

  hidden: blocks' outputs [B, N, D] whose tokens 1 .. rows^2 are a row-major rows x rows patch grid (token 0
  the [CLS]; text tokens, if any, after the patches). -> float32 [B, len(layers) * cells^2 * D], per block
  its cells in row-major order.
  """
  if rows % cells:
    raise ValueError(f"a {cells} x {cells} pooling grid must divide the image's {rows} x {rows} patches; pick "
                     f"a grid that divides {rows}")
  size = rows // cells
  pooled = []
  for i in layers:
    batch, _, width = hidden[i].shape
    patches = hidden[i][:, 1:1 + rows * rows].astype(jnp.float32)
    grid = patches.reshape(batch, cells, size, cells, size, width).mean(axis=(2, 4))
    pooled.append(grid.reshape(batch, cells * cells * width))
  return jnp.concatenate(pooled, axis=-1)


class MultiHeadAttention(nn.Module):
  """Self-attention with one fused qkv projection. x [B, N, D], mask bool broadcastable to [B, H, N, N]."""

  width: int
  heads: int
  dtype: jnp.dtype = jnp.float32

  @nn.compact
  def __call__(self, x: jax.Array, mask: jax.Array | None = None) -> jax.Array:
    if self.width % self.heads:
      raise ValueError(f"width {self.width} is not divisible by {self.heads} heads")
    batch, length, _ = x.shape
    head_dim = self.width // self.heads
    dense = lambda features, name: nn.Dense(
        features, dtype=self.dtype, kernel_init=nn.initializers.xavier_uniform(), name=name)
    qkv = dense(3 * self.width, "qkv")(x).reshape(batch, length, 3, self.heads, head_dim)
    query, key, value = qkv[:, :, 0], qkv[:, :, 1], qkv[:, :, 2]
    # Logits and softmax in float32: bf16 logits lose the small differences that attention relies on.
    logits = jnp.einsum("bqhd,bkhd->bhqk", query, key, preferred_element_type=jnp.float32)
    logits = logits / np.sqrt(head_dim)
    if mask is not None:
      # finfo.min rather than -inf keeps a row whose keys are all masked finite (uniform weights).
      logits = jnp.where(mask, logits, jnp.finfo(jnp.float32).min)
    weights = jax.nn.softmax(logits, axis=-1).astype(self.dtype)
    out = jnp.einsum("bhqk,bkhd->bqhd", weights, value).reshape(batch, length, self.width)
    return dense(self.width, "out")(out)


class MlpBlock(nn.Module):
  """Dense(hidden) -> GELU (tanh approximation, as M3AE) -> Dense(out)."""

  hidden: int
  out: int
  dtype: jnp.dtype = jnp.float32

  @nn.compact
  def __call__(self, x: jax.Array) -> jax.Array:
    init = nn.initializers.xavier_uniform()
    x = nn.Dense(self.hidden, dtype=self.dtype, kernel_init=init, name="fc1")(x)
    x = nn.gelu(x, approximate=True)
    return nn.Dense(self.out, dtype=self.dtype, kernel_init=init, name="fc2")(x)


class EncoderBlock(nn.Module):
  """Pre-LN block: x + Attn(LN(x)), then x + MLP(LN(x)). [B, N, D] -> [B, N, D]."""

  width: int
  heads: int
  mlp_ratio: int = 4
  dtype: jnp.dtype = jnp.float32

  @nn.compact
  def __call__(self, x: jax.Array, mask: jax.Array | None = None) -> jax.Array:
    norm = lambda name: nn.LayerNorm(epsilon=LAYER_NORM_EPS, dtype=self.dtype, name=name)
    x = x + MultiHeadAttention(self.width, self.heads, self.dtype, name="attn")(norm("norm1")(x), mask)
    return x + MlpBlock(self.width * self.mlp_ratio, self.width, self.dtype, name="mlp")(norm("norm2")(x))


class Encoder(nn.Module):
  """`depth` pre-LN blocks and a final LayerNorm.

  __call__(x [B, N, D], mask) -> (LN(last block output) [B, N, D], [depth x [B, N, D]] block outputs
  before the final LayerNorm, which InstructRL pools into multi-scale features).
  """

  width: int
  depth: int
  heads: int
  mlp_ratio: int = 4
  dtype: jnp.dtype = jnp.float32

  @nn.compact
  def __call__(self, x: jax.Array, mask: jax.Array | None = None) -> tuple[jax.Array, list[jax.Array]]:
    hidden = []
    for i in range(self.depth):
      x = EncoderBlock(self.width, self.heads, self.mlp_ratio, self.dtype, name=f"block_{i}")(x, mask)
      hidden.append(x)
    return nn.LayerNorm(epsilon=LAYER_NORM_EPS, dtype=self.dtype, name="norm")(x), hidden
