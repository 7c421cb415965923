"""CLIP-style dual encoder: the paper's CLIP-RL baseline, pretrained contrastively on our own pairs.

Image tower: pre-LN ViT (same blocks as M3AE) on [cls, patches] with 2-D sin-cos positions (fixed
positions let one model run at 128 and 256 px) and CLIP's extra LayerNorm before the blocks; the
embedding is the final-LN cls token, projected. Text tower: transformer over the bert-base-uncased ids
with padding masked; the embedding is the masked mean of the final-LN output, projected. (OpenAI's
CLIP reads a causal text tower at its end-of-text token; our tokenizer has no such token, so the
bidirectional masked mean stands in for it.)

Policy features ("multi-scale like ours"): every chosen block of each tower mean-pooled (the image
tower over cls + patches, the text tower over non-pad tokens), image features then text features.

Shapes: B batch, L text length, Di / Dt tower widths, E embedding width.
"""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jnp

from mjx_instruct.models import m3ae as m3ae_lib
from mjx_instruct.models import transformer as tfm

CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)

# size -> (text width, text depth, text heads, embedding width), after OpenAI/OpenCLIP where they exist.
TEXT_SIZES = {
    "tiny": (256, 12, 4, 256),
    "small": (384, 12, 6, 384),
    "base": (512, 12, 8, 512),
    "large": (768, 12, 12, 768),
    "huge": (1024, 24, 16, 1024),
}


@dataclasses.dataclass(frozen=True)
class CLIPConfig:
  image_width: int = 768
  image_depth: int = 12
  image_heads: int = 12
  patch_size: int = 16
  text_width: int = 512
  text_depth: int = 12
  text_heads: int = 8
  embed_dim: int = 512
  mlp_ratio: int = 4
  vocab_size: int = m3ae_lib.VOCAB_SIZE
  image_mean: tuple[float, float, float] = CLIP_MEAN
  image_std: tuple[float, float, float] = CLIP_STD
  dtype: str = "float32"


def clip_config(name: str = "B/16", **overrides) -> CLIPConfig:
  """"B/16", "B/32", "L/16", ...: the image tower matches the M3AE size of the same name.

  The M3AE-style overrides width/depth/heads size both towers (and the embedding) alike, so a shrunken
  CLIP-RL matches a shrunken InstructRL encoder; decoder_* overrides (an M3AE's) are ignored.
  """
  size, patch = m3ae_lib.parse_model_name(name)
  width, depth, heads = m3ae_lib.SIZES[size]
  text_width, text_depth, text_heads, embed = TEXT_SIZES[size]
  config = CLIPConfig(width, depth, heads, patch, text_width, text_depth, text_heads, embed)
  for shared, towers in (("width", ("image_width", "text_width", "embed_dim")), ("depth", ("image_depth", "text_depth")),
                         ("heads", ("image_heads", "text_heads"))):
    if shared in overrides:
      value = overrides.pop(shared)
      overrides.update({t: value for t in towers})
  overrides = {k: v for k, v in overrides.items() if not k.startswith("decoder_")}
  return dataclasses.replace(config, **overrides)


class ImageTower(nn.Module):
  """uint8 [B, H, W, 3] -> (final-LN output [B, 1 + P, Di], block outputs [depth x [B, 1 + P, Di]])."""

  config: CLIPConfig

  @nn.compact
  def __call__(self, images: jax.Array) -> tuple[jax.Array, list[jax.Array]]:
    cfg = self.config
    dtype = jnp.dtype(cfg.dtype)
    patches = tfm.patchify(tfm.normalize_images(images, cfg.image_mean, cfg.image_std), cfg.patch_size)
    embed = nn.Dense(cfg.image_width, dtype=dtype, kernel_init=nn.initializers.xavier_uniform(), name="patch_embed")
    x = embed(patches)
    rows, cols = images.shape[-3] // cfg.patch_size, images.shape[-2] // cfg.patch_size
    x = x + jnp.asarray(tfm.sincos_positions_2d(cfg.image_width, rows, cols), x.dtype)
    cls = self.param("cls_token", nn.initializers.normal(0.02), (cfg.image_width,))
    x = jnp.concatenate([jnp.broadcast_to(cls.astype(x.dtype), (x.shape[0], 1, cfg.image_width)), x], axis=1)
    x = nn.LayerNorm(epsilon=tfm.LAYER_NORM_EPS, dtype=dtype, name="pre_norm")(x)
    return tfm.Encoder(cfg.image_width, cfg.image_depth, cfg.image_heads, cfg.mlp_ratio, dtype, name="transformer")(x)


class TextTower(nn.Module):
  """tokens [B, L], padding [B, L] -> (final-LN output [B, L, Dt], block outputs [depth x [B, L, Dt]])."""

  config: CLIPConfig

  @nn.compact
  def __call__(self, tokens: jax.Array, padding_mask: jax.Array) -> tuple[jax.Array, list[jax.Array]]:
    cfg = self.config
    dtype = jnp.dtype(cfg.dtype)
    x = nn.Embed(cfg.vocab_size, cfg.text_width, dtype=dtype, embedding_init=nn.initializers.normal(0.02),
                 name="token_embed")(tokens)
    x = x + jnp.asarray(tfm.sincos_positions_1d(cfg.text_width, tokens.shape[-1]), x.dtype)
    encoder = tfm.Encoder(cfg.text_width, cfg.text_depth, cfg.text_heads, cfg.mlp_ratio, dtype, name="transformer")
    return encoder(x, tfm.key_mask_from_padding(padding_mask))


class CLIP(nn.Module):
  """__call__(images, tokens, padding_mask) -> (image emb [B, E], text emb [B, E], both unit norm; scale)."""

  config: CLIPConfig

  def setup(self):
    cfg = self.config
    self.image_tower = ImageTower(cfg)
    self.text_tower = TextTower(cfg)
    self.image_projection = nn.Dense(cfg.embed_dim, use_bias=False, dtype=jnp.float32)
    self.text_projection = nn.Dense(cfg.embed_dim, use_bias=False, dtype=jnp.float32)
    self.log_logit_scale = self.param("log_logit_scale", nn.initializers.constant(tfm.LOG_LOGIT_SCALE_INIT), ())

  def embed_images(self, images: jax.Array) -> jax.Array:
    out, _ = self.image_tower(images)
    return tfm.unit_vectors(self.image_projection(out[:, 0].astype(jnp.float32)))

  def embed_text(self, tokens: jax.Array, padding_mask: jax.Array) -> jax.Array:
    out, _ = self.text_tower(tokens, padding_mask)
    return tfm.unit_vectors(self.text_projection(tfm.masked_mean(out, padding_mask)))

  def __call__(self, images: jax.Array, tokens: jax.Array, padding_mask: jax.Array):
    scale = tfm.capped_logit_scale(self.log_logit_scale)
    return self.embed_images(images), self.embed_text(tokens, padding_mask), scale

  def multiscale(
      self, images: jax.Array, tokens: jax.Array | None, padding_mask: jax.Array | None,
      image_layers: tuple[int, ...], text_layers: tuple[int, ...],
  ) -> jax.Array:
    """float32 [B, len(image_layers) * Di + len(text_layers) * Dt]; tokens=None gives image features only."""
    _, image_hidden = self.image_tower(images)
    no_padding = jnp.zeros(image_hidden[0].shape[:2], jnp.float32)
    features = [tfm.pooled_layers(image_hidden, no_padding, image_layers)]
    if tokens is not None:
      _, text_hidden = self.text_tower(tokens, padding_mask)
      features.append(tfm.pooled_layers(text_hidden, padding_mask, text_layers))
    return jnp.concatenate(features, axis=-1)


def contrastive_loss(
    image_emb: jax.Array, text_emb: jax.Array, logit_scale: jax.Array, tokens: jax.Array, padding_mask: jax.Array
) -> tuple[jax.Array, dict[str, jax.Array]]:
  """Symmetric InfoNCE over the batch -> (loss, {"accuracy"}).

  Templated captions repeat within a batch, so every pair whose captions are identical counts as a
  positive (targets spread evenly over them) instead of penalising the model for matching them.
  """
  logits = logit_scale * image_emb @ text_emb.T
  real = padding_mask < 0.5
  same_caption = jnp.all((tokens[:, None] == tokens[None]) | ~(real[:, None] | real[None]), axis=-1)
  targets = same_caption.astype(jnp.float32)
  targets = targets / jnp.sum(targets, axis=-1, keepdims=True)
  image_to_text = -jnp.mean(jnp.sum(targets * jax.nn.log_softmax(logits, axis=1), axis=1))
  text_to_image = -jnp.mean(jnp.sum(targets.T * jax.nn.log_softmax(logits, axis=0), axis=0))
  hits = jnp.take_along_axis(same_caption, jnp.argmax(logits, axis=1)[:, None], axis=1)
  metrics = {"accuracy": jnp.mean(hits.astype(jnp.float32)), "logit_scale": logit_scale}
  return 0.5 * (image_to_text + text_to_image), metrics


def init_clip(rng: jax.Array, config: CLIPConfig, image_size: int = 256, text_length: int = 64) -> dict:
  images = jnp.zeros((1, image_size, image_size, 3), jnp.uint8)
  tokens = jnp.zeros((1, text_length), jnp.int32)
  return CLIP(config).init(rng, images, tokens, jnp.zeros((1, text_length)))["params"]


def encode_multiscale(
    params: dict, images: jax.Array, tokens: jax.Array | None, padding_mask: jax.Array | None,
    *, config: CLIPConfig, selection: str = "all",
) -> jax.Array:
  """CLIP-RL features: [B, n_img * Di + n_txt * Dt] with the same layer selection applied to each tower."""
  image_layers = tfm.select_layers(config.image_depth, selection)
  text_layers = tfm.select_layers(config.text_depth, selection)
  return CLIP(config).apply({"params": params}, images, tokens, padding_mask, image_layers, text_layers,
                            method=CLIP.multiscale)
