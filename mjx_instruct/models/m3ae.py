"""M3AE: the multimodal masked autoencoder that InstructRL uses as its vision-language encoder.

Sequence fed to the encoder: [cls, image patches, text tokens]. Patches (flattened row, col, C) are
embedded by one Dense and get fixed 2-D sin-cos positions and an image type embedding; text ids get an
Embed(30522, D), 1-D sin-cos positions and a text type embedding. Pretraining masks 75% of the patches
and 75% of the text positions, encodes only the kept ones, and a narrower decoder (dropped afterwards)
reconstructs normalised pixels (MSE on masked patches) and token ids (cross-entropy on masked, non-pad
tokens); the losses live in mjx_instruct/models/pretrain.py.

Parameters: M3AE(config) holds {"encoder": ..., "decoder": ...}; after pretraining keep
params["encoder"] and use M3AEEncoder / encode_multiscale.

Shapes: B batch, H x W image, p patch size, P = (H/p)(W/p) patches, L text length, D width.
Padding masks are float32 with 1.0 at padding (mjx_instruct/data/tokenizer.py).
"""

from __future__ import annotations

import dataclasses
import re

import flax.linen as nn
import jax
import jax.numpy as jnp

from mjx_instruct.models import transformer as tfm

VOCAB_SIZE = 30522

# name -> (width, depth, heads). small..huge are M3AE's; tiny is ViT-Ti (M3AE released none).
SIZES = {
    "tiny": (192, 12, 3),
    "small": (384, 12, 6),
    "base": (768, 12, 12),
    "large": (1024, 24, 16),
    "huge": (1280, 32, 16),
}
SIZE_ALIASES = {"Ti": "tiny", "S": "small", "B": "base", "L": "large", "H": "huge"}


@dataclasses.dataclass(frozen=True)
class M3AEConfig:
  """Architecture and pretraining objective of M3AE (defaults: M3AE-B/16 as in the paper)."""

  width: int = 768
  depth: int = 12
  heads: int = 12
  mlp_ratio: int = 4
  patch_size: int = 16
  vocab_size: int = VOCAB_SIZE
  decoder_width: int = 512
  decoder_depth: int = 8
  decoder_heads: int = 16
  image_mask_ratio: float = 0.75
  text_mask_ratio: float = 0.75
  image_loss_weight: float = 1.0
  text_loss_weight: float = 0.5
  # InstructRL appendix: weight of the masked-token loss on unpaired (text-only) data.
  text_only_loss_weight: float = 0.1
  # Not M3AE's (0 = off): a CLIP-style InfoNCE between the encoder's image-only and caption-only
  # encodings of each pair. Our small runs learn no image-text alignment from masking alone.
  contrastive_loss_weight: float = 0.0
  contrastive_dim: int = 256
  image_mean: tuple[float, float, float] = tfm.CC12M_MEAN
  image_std: tuple[float, float, float] = tfm.CC12M_STD
  dtype: str = "float32"


def parse_model_name(name: str) -> tuple[str, int]:
  """"B/16", "base/16", "L/14" or "base" (patch 16) -> (size name, patch size)."""
  match = re.fullmatch(r"([A-Za-z]+)(?:/(\d+))?", name)
  if match is None:
    raise ValueError(f"bad model name {name!r}; use e.g. 'B/16', 'large/16', 'tiny/32'")
  size = SIZE_ALIASES.get(match.group(1), match.group(1))
  if size not in SIZES:
    raise ValueError(f"unknown model size {match.group(1)!r}; known: {sorted(SIZES)} or {sorted(SIZE_ALIASES)}")
  return size, int(match.group(2) or 16)


def m3ae_config(name: str = "B/16", **overrides) -> M3AEConfig:
  """Config by name ("B/16", "H/16", "tiny/32", ...); keyword overrides replace any field."""
  size, patch = parse_model_name(name)
  width, depth, heads = SIZES[size]
  return dataclasses.replace(M3AEConfig(width=width, depth=depth, heads=heads, patch_size=patch), **overrides)


def _cast(value, like: jax.Array) -> jax.Array:
  """Casts float32 constants/params to the activation dtype so bf16 runs are not silently promoted."""
  return jnp.asarray(value, like.dtype)


def _token_param(module: nn.Module, name: str, width: int) -> jax.Array:
  return module.param(name, nn.initializers.normal(stddev=0.02), (width,))


class M3AEEncoder(nn.Module):
  """The encoder; either modality may be None (image-only or text-only sequences)."""

  config: M3AEConfig

  def setup(self):
    cfg = self.config
    dtype = jnp.dtype(cfg.dtype)
    self.patch_embed = nn.Dense(cfg.width, dtype=dtype, kernel_init=nn.initializers.xavier_uniform())
    self.text_embed = nn.Embed(cfg.vocab_size, cfg.width, dtype=dtype, embedding_init=nn.initializers.normal(1.0))
    self.cls_token = _token_param(self, "cls_token", cfg.width)
    self.image_type = _token_param(self, "image_type", cfg.width)
    self.text_type = _token_param(self, "text_type", cfg.width)
    self.transformer = tfm.Encoder(cfg.width, cfg.depth, cfg.heads, cfg.mlp_ratio, dtype)

  def image_patches(self, images: jax.Array) -> jax.Array:
    """uint8 [B, H, W, 3] -> normalised patches [B, P, p*p*3] (also the pretraining target)."""
    cfg = self.config
    return tfm.patchify(tfm.normalize_images(images, cfg.image_mean, cfg.image_std), cfg.patch_size)

  def embed_images(self, images: jax.Array) -> jax.Array:
    """uint8 [B, H, W, 3] -> [B, P, D] patch embeddings with positions and type."""
    cfg = self.config
    rows, cols = images.shape[-3] // cfg.patch_size, images.shape[-2] // cfg.patch_size
    x = self.patch_embed(self.image_patches(images))
    return x + _cast(tfm.sincos_positions_2d(cfg.width, rows, cols), x) + _cast(self.image_type, x)

  def embed_text(self, tokens: jax.Array) -> jax.Array:
    """int32 [B, L] -> [B, L, D] token embeddings with positions and type."""
    x = self.text_embed(tokens)
    return x + _cast(tfm.sincos_positions_1d(self.config.width, tokens.shape[-1]), x) + _cast(self.text_type, x)

  def encode_embeddings(
      self, image_x: jax.Array | None, text_x: jax.Array | None, text_padding: jax.Array | None
  ) -> tuple[jax.Array, list[jax.Array], jax.Array]:
    """Runs [cls, image_x, text_x] through the blocks.

    Returns (final-LN output [B, N, D], block outputs [depth x [B, N, D]], padding [B, N]).
    """
    parts = [x for x in (image_x, text_x) if x is not None]
    batch = parts[0].shape[0]
    dtype = parts[0].dtype
    cls = jnp.broadcast_to(self.cls_token.astype(dtype), (batch, 1, self.config.width))
    x = jnp.concatenate([cls] + parts, axis=1)
    paddings = [jnp.zeros((batch, 1 + (0 if image_x is None else image_x.shape[1])), jnp.float32)]
    if text_x is not None:
      paddings.append(text_padding.astype(jnp.float32))
    padding = jnp.concatenate(paddings, axis=1)
    out, hidden = self.transformer(x, tfm.key_mask_from_padding(padding))
    return out, hidden, padding

  def __call__(
      self, images: jax.Array | None, tokens: jax.Array | None, padding_mask: jax.Array | None
  ) -> tuple[jax.Array, list[jax.Array], jax.Array]:
    """Unmasked encoding of images uint8 [B, H, W, 3] and/or tokens [B, L] (see encode_embeddings)."""
    image_x = None if images is None else self.embed_images(images)
    text_x = None if tokens is None else self.embed_text(tokens)
    return self.encode_embeddings(image_x, text_x, padding_mask)

  def multiscale(
      self, images: jax.Array | None, tokens: jax.Array | None, padding_mask: jax.Array | None,
      layers: tuple[int, ...] | None = None, grid: int = 0,
  ) -> jax.Array:
    """Mean over the sequence (cls, patches, non-pad tokens) of each chosen block's output, concatenated.

    -> float32 [B, len(layers) * D]; layers defaults to all blocks. grid > 0 (ours, not the paper's) appends
    tfm.grid_pooled_layers of the same blocks -> [B, len(layers) * (1 + grid^2) * D].
    """
    _, hidden, padding = self(images, tokens, padding_mask)
    layers = tuple(range(self.config.depth)) if layers is None else layers
    pooled = tfm.pooled_layers(hidden, padding, layers)
    if not grid:
      return pooled
    rows = images.shape[-3] // self.config.patch_size
    return jnp.concatenate([pooled, tfm.grid_pooled_layers(hidden, layers, rows, grid)], axis=-1)

  def layer_stack(
      self, images: jax.Array | None, tokens: jax.Array | None, padding_mask: jax.Array | None,
      layers: tuple[int, ...] | None = None,
  ) -> jax.Array:
    """Like multiscale but stacked per layer: float32 [B, len(layers), D] (FiLM fusion needs this)."""
    features = self.multiscale(images, tokens, padding_mask, layers)
    return features.reshape(features.shape[0], -1, self.config.width)


def random_keep(rng: jax.Array, batch: int, length: int, keep: int) -> tuple[jax.Array, jax.Array, jax.Array]:
  """Per-example random subset of `keep` positions out of `length`.

  Returns keep_ids int32 [B, keep], restore int32 [B, length] (inverse permutation: gathering
  concat(kept, dropped) with it restores the original order) and masked float32 [B, length], 1.0 at
  dropped positions. (M3AE's reference shares one permutation across the batch; per-example noise
  gives the same expectation with less variance.)
  """
  shuffle = jnp.argsort(jax.random.uniform(rng, (batch, length)), axis=1)
  restore = jnp.argsort(shuffle, axis=1)  # restore[b, i] = rank of position i in the shuffle
  return shuffle[:, :keep], restore, (restore >= keep).astype(jnp.float32)


def kept_count(length: int, mask_ratio: float) -> int:
  """How many of `length` positions the encoder sees (M3AE's rounding)."""
  return int(length * (1.0 - mask_ratio))


def _gather(x: jax.Array, ids: jax.Array) -> jax.Array:
  """x [B, N, ...] gathered along N with ids [B, M] -> [B, M, ...]."""
  return jnp.take_along_axis(x, ids.reshape(ids.shape + (1,) * (x.ndim - 2)), axis=1)


class TokenHead(nn.Module):
  """Token logits, float32 (a bf16 softmax over 30522 classes is too coarse for the loss).

  Parameters are nn.Dense's (kernel [D, vocab_size], bias [vocab_size]), so checkpoints map one to one.
  vocabulary: optional int32 [V] ids; logits are then computed for those columns only, [..., V]. A
  pretraining corpus uses ~1k of the 30522 wordpieces, and the full [B, L, 30522] logits and their
  softmax would otherwise cost more than the rest of the model together.
  """

  vocab_size: int

  @nn.compact
  def __call__(self, x: jax.Array, vocabulary: jax.Array | None = None) -> jax.Array:
    kernel = self.param("kernel", nn.initializers.xavier_uniform(), (x.shape[-1], self.vocab_size))
    bias = self.param("bias", nn.initializers.zeros, (self.vocab_size,))
    if vocabulary is not None:
      kernel, bias = jnp.take(kernel, vocabulary, axis=1), jnp.take(bias, vocabulary)
    return jnp.dot(x.astype(jnp.float32), kernel) + bias


class M3AEDecoder(nn.Module):
  """Fills dropped positions with mask tokens and predicts pixels and token logits."""

  config: M3AEConfig

  def setup(self):
    cfg = self.config
    dtype = jnp.dtype(cfg.dtype)
    init = nn.initializers.xavier_uniform()
    self.input_projection = nn.Dense(cfg.decoder_width, dtype=dtype, kernel_init=init)
    self.image_mask_token = _token_param(self, "image_mask_token", cfg.decoder_width)
    self.text_mask_token = _token_param(self, "text_mask_token", cfg.decoder_width)
    self.image_type = _token_param(self, "image_type", cfg.decoder_width)
    self.text_type = _token_param(self, "text_type", cfg.decoder_width)
    self.transformer = tfm.Encoder(cfg.decoder_width, cfg.decoder_depth, cfg.decoder_heads, cfg.mlp_ratio, dtype)
    self.image_head = nn.Dense(cfg.patch_size * cfg.patch_size * 3, dtype=dtype, kernel_init=init)
    self.text_head = TokenHead(cfg.vocab_size)

  def _unshuffle(self, kept: jax.Array, restore: jax.Array, mask_token: jax.Array) -> jax.Array:
    batch, length = restore.shape
    dropped = jnp.broadcast_to(mask_token.astype(kept.dtype), (batch, length - kept.shape[1], kept.shape[2]))
    return _gather(jnp.concatenate([kept, dropped], axis=1), restore)

  def __call__(
      self, encoded: jax.Array, image_restore: jax.Array | None, image_grid: tuple[int, int] | None,
      text_restore: jax.Array | None, text_padding: jax.Array | None, vocabulary: jax.Array | None = None,
  ) -> tuple[jax.Array | None, jax.Array | None]:
    """encoded: encoder output [B, 1 + kept patches + kept tokens, D] in that order.

    Returns (pixels [B, P, p*p*3] or None, token logits float32 [B, L, V] or None), V = vocab_size,
    or len(vocabulary) when given (see TokenHead).
    """
    cfg = self.config
    x = self.input_projection(encoded)
    batch = x.shape[0]
    parts, paddings = [x[:, :1]], [jnp.zeros((batch, 1), jnp.float32)]
    start = 1
    num_patches = 0
    if image_restore is not None:
      num_patches = image_restore.shape[1]
      kept = kept_count(num_patches, cfg.image_mask_ratio)
      image_x = self._unshuffle(x[:, start:start + kept], image_restore, self.image_mask_token)
      image_x = image_x + _cast(tfm.sincos_positions_2d(cfg.decoder_width, *image_grid), x)
      parts.append(image_x + _cast(self.image_type, x))
      paddings.append(jnp.zeros((batch, num_patches), jnp.float32))
      start += kept
    if text_restore is not None:
      length = text_restore.shape[1]
      text_x = self._unshuffle(x[:, start:], text_restore, self.text_mask_token)
      text_x = text_x + _cast(tfm.sincos_positions_1d(cfg.decoder_width, length), x)
      parts.append(text_x + _cast(self.text_type, x))
      paddings.append(text_padding.astype(jnp.float32))
    mask = tfm.key_mask_from_padding(jnp.concatenate(paddings, axis=1))
    decoded, _ = self.transformer(jnp.concatenate(parts, axis=1), mask)
    pixels = None if image_restore is None else self.image_head(decoded[:, 1:1 + num_patches])
    logits = None if text_restore is None else self.text_head(decoded[:, 1 + num_patches:], vocabulary)
    return pixels, logits


class ContrastiveHead(nn.Module):
  """Pooled unimodal encodings [B, D] -> (unit image and text embeddings [B, E], temperature)."""

  embed_dim: int

  @nn.compact
  def __call__(self, image: jax.Array, text: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    image = tfm.unit_vectors(nn.Dense(self.embed_dim, use_bias=False, name="image_projection")(image))
    text = tfm.unit_vectors(nn.Dense(self.embed_dim, use_bias=False, name="text_projection")(text))
    log_scale = self.param("log_logit_scale", nn.initializers.constant(tfm.LOG_LOGIT_SCALE_INIT), ())
    return image, text, tfm.capped_logit_scale(log_scale)


class M3AE(nn.Module):
  """Encoder + decoder for masked pretraining. Needs the "masking" rng.

  __call__(images, tokens, padding_mask, vocabulary=None) returns a dict:
    pixels [B, P, p*p*3] / target_pixels [B, P, p*p*3] / image_masked [B, P]   (if images given)
    logits [B, L, V] / text_masked [B, L]                                      (if tokens given)
  where *_masked is 1.0 at positions the encoder did not see. With contrastive_loss_weight > 0 and
  both modalities, also image_embedding / text_embedding [B, E] (unit norm) and logit_scale (): the
  unmasked image alone (cls output) and the caption alone (mean over cls and its non-pad tokens) through
  the same encoder.
  """

  config: M3AEConfig

  def setup(self):
    self.encoder = M3AEEncoder(self.config)
    self.decoder = M3AEDecoder(self.config)
    if self.config.contrastive_loss_weight > 0:
      self.contrastive = ContrastiveHead(self.config.contrastive_dim)

  def __call__(self, images: jax.Array | None, tokens: jax.Array | None, padding_mask: jax.Array | None,
               vocabulary: jax.Array | None = None) -> dict:
    cfg = self.config
    out = {}
    image_x = text_x = image_restore = text_restore = image_grid = kept_padding = None
    if images is not None:
      image_grid = (images.shape[-3] // cfg.patch_size, images.shape[-2] // cfg.patch_size)
      image_embedded = self.encoder.embed_images(images)
      batch, num_patches = image_embedded.shape[:2]
      keep_ids, image_restore, out["image_masked"] = random_keep(
          self.make_rng("masking"), batch, num_patches, kept_count(num_patches, cfg.image_mask_ratio))
      image_x = _gather(image_embedded, keep_ids)
      out["target_pixels"] = self.encoder.image_patches(images)
    if tokens is not None:
      text_embedded = self.encoder.embed_text(tokens)
      batch, length = tokens.shape
      keep_ids, text_restore, out["text_masked"] = random_keep(
          self.make_rng("masking"), batch, length, kept_count(length, cfg.text_mask_ratio))
      text_x = _gather(text_embedded, keep_ids)
      kept_padding = _gather(padding_mask, keep_ids)
    if cfg.contrastive_loss_weight > 0 and images is not None and tokens is not None:
      image_alone, _, _ = self.encoder.encode_embeddings(image_embedded, None, None)
      text_alone, _, text_padding = self.encoder.encode_embeddings(None, text_embedded, padding_mask)
      out["image_embedding"], out["text_embedding"], out["logit_scale"] = self.contrastive(
          image_alone[:, 0].astype(jnp.float32), tfm.masked_mean(text_alone, text_padding))
    encoded, _, _ = self.encoder.encode_embeddings(image_x, text_x, kept_padding)
    pixels, logits = self.decoder(encoded, image_restore, image_grid, text_restore, padding_mask, vocabulary)
    if pixels is not None:
      out["pixels"] = pixels.astype(jnp.float32)
    if logits is not None:
      out["logits"] = logits
    return out


def init_m3ae(rng: jax.Array, config: M3AEConfig, image_size: int = 256, text_length: int = 64) -> dict:
  """Random {"encoder", "decoder"} parameters (shapes do not depend on image size or text length)."""
  images = jnp.zeros((1, image_size, image_size, 3), jnp.uint8)
  tokens = jnp.zeros((1, text_length), jnp.int32)
  padding = jnp.zeros((1, text_length), jnp.float32)
  params_rng, masking_rng = jax.random.split(rng)
  return M3AE(config).init({"params": params_rng, "masking": masking_rng}, images, tokens, padding)["params"]


def init_m3ae_encoder(rng: jax.Array, config: M3AEConfig, image_size: int = 256, text_length: int = 64) -> dict:
  """Random encoder-only parameters (what downstream code uses; equals init_m3ae(...)["encoder"] in structure)."""
  images = jnp.zeros((1, image_size, image_size, 3), jnp.uint8)
  tokens = jnp.zeros((1, text_length), jnp.int32)
  return M3AEEncoder(config).init(rng, images, tokens, jnp.zeros((1, text_length)))["params"]


def encode_multiscale(
    params: dict, images: jax.Array | None, tokens: jax.Array | None, padding_mask: jax.Array | None,
    *, config: M3AEConfig, selection: str = "all", grid: int = 0,
) -> jax.Array:
  """InstructRL's representation: joint encoding, every chosen block mean-pooled, concatenated.

  params: encoder parameters. images uint8 [B, H, W, 3]; tokens int32 [B, L]; padding_mask [B, L].
  Pass tokens=None for image-only encoding (the "without instruction" variant).
  Returns float32 [B, len(select_layers(depth, selection)) * D]; with "all", [B, depth * D]; grid > 0 also
  pools each block over a grid x grid layout of the patches (M3AEEncoder.multiscale): (1 + grid^2) times wider.
  """
  layers = tfm.select_layers(config.depth, selection)
  return M3AEEncoder(config).apply(
      {"params": params}, images, tokens, padding_mask, layers, grid, method=M3AEEncoder.multiscale)
