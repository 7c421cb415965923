"""One interface over every vision-language representation the paper compares.

FeatureConfig picks a row of the paper's tables; FeatureEncoder turns (images, instruction tokens)
into the per-camera feature vector h that the policy consumes:

  encoder="m3ae"    InstructRL: joint image+text M3AE encoding, multi-scale       [B, n * D]
  encoder="concat"  fusion ablation: image-only and text-only M3AE passes         [B, 2 * n * D]
  encoder="film"    fusion ablation: text FiLM-modulates vision layer-wise         [B, n * D]
  encoder="clip"    CLIP-RL: CLIP image tower + text tower features               [B, n * Di + n * Dt]
  encoder="bert"    BERT-RL: vision tower trained from scratch + MiniLM text      [B, n * Dv + 6 * 384]
  use_instruction=False   "without instructions": the encoder never sees the text
  pretrained=False        "from scratch": random init, the encoder trains with the policy
  finetune=True           gradients also flow into pretrained encoder weights

Frozen components get jax.lax.stop_gradient inside __call__, so a training step can differentiate
through the encoder unconditionally and only trainable parts move. When `trainable` is False the
features depend on nothing trainable and can be computed once per dataset and cached.

Parameters are a dict of components: {"m3ae"} (+ {"film"}), {"clip"}, or {"bert", "vision"}. Put
pretrained weights (mjx_instruct/models/weights.py, or our own pretraining) into those slots.
Images: uint8 [B, H, W, 3]; tokens int32 [B, L] without [CLS]/[SEP]; padding_mask 1.0 = pad.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from mjx_instruct.models import bert as bert_lib
from mjx_instruct.models import clip as clip_lib
from mjx_instruct.models import fusion
from mjx_instruct.models import m3ae as m3ae_lib
from mjx_instruct.models import transformer as tfm

ENCODERS = ("m3ae", "concat", "film", "clip", "bert")


@dataclasses.dataclass(frozen=True)
class FeatureConfig:
  encoder: str = "m3ae"
  model: str = "B/16"  # size/patch of the M3AE, CLIP or (for "bert") the vision tower
  selection: str = "all"  # feature selection: all, last, second_to_last, first:K, last:K
  use_instruction: bool = True
  pretrained: bool = True
  finetune: bool = False
  dtype: str = "float32"
  # Ours, not the paper's (encoder="m3ae" only): > 0 appends each chosen block's patch outputs averaged over a
  # grid x grid layout of the image, so the features keep where things are; mean pooling alone locates a
  # small object only to ~6 cm (experiments/RESULTS.md, localisation probe). Must divide the patch rows.
  grid: int = 0


class FeatureEncoder:
  """Builds the models for a FeatureConfig. model_overrides replace fields of the M3AE/CLIP config
  (tests use tiny widths); bert_config replaces MiniLM-L6's."""

  def __init__(self, config: FeatureConfig, bert_config: bert_lib.BertConfig | None = None, **model_overrides):
    if config.encoder not in ENCODERS:
      raise ValueError(f"unknown encoder {config.encoder!r}; choose from {ENCODERS}")
    if config.grid < 0 or (config.grid and config.encoder != "m3ae"):
      raise ValueError(f"features.grid={config.grid}: grid pooling is a non-negative size and exists for "
                       f"encoder='m3ae' only (got {config.encoder!r}); set encoder.features.grid=0")
    self.config = config
    overrides = dict(dtype=config.dtype, **model_overrides)
    if config.encoder == "clip":
      self.clip_config = clip_lib.clip_config(config.model, **overrides)
    else:
      self.m3ae_config = m3ae_lib.m3ae_config(config.model, **overrides)
    if config.encoder == "bert":
      self.bert_config = dataclasses.replace(bert_config or bert_lib.BertConfig(), dtype=config.dtype)

  @property
  def trainable(self) -> bool:
    """Whether any parameter upstream of the features receives gradients."""
    cfg = self.config
    film_layers_used = cfg.encoder == "film" and cfg.use_instruction
    return cfg.finetune or not cfg.pretrained or cfg.encoder == "bert" or film_layers_used

  def component_trainable(self, name: str) -> bool:
    """Whether parameter component `name` (a key of init()'s dict) learns; the rest is stop_gradient'ed."""
    if name in ("film", "vision"):  # FiLM layers and BERT-RL's vision tower always learn with the policy
      return True
    return self.config.finetune or not self.config.pretrained

  @property
  def feature_dim(self) -> int:
    cfg = self.config
    if cfg.encoder == "clip":
      c = self.clip_config
      image = len(tfm.select_layers(c.image_depth, cfg.selection)) * c.image_width
      return image + (len(tfm.select_layers(c.text_depth, cfg.selection)) * c.text_width if cfg.use_instruction else 0)
    m = self.m3ae_config
    vision = len(tfm.select_layers(m.depth, cfg.selection)) * m.width * (1 + cfg.grid ** 2)
    if not cfg.use_instruction or cfg.encoder in ("m3ae", "film"):
      return vision
    if cfg.encoder == "concat":
      return 2 * vision
    b = self.bert_config
    return vision + len(tfm.select_layers(b.depth, cfg.selection)) * b.width

  def init(self, rng: jax.Array, image_size: int = 256, text_length: int = 64) -> dict:
    """Random parameters for every component."""
    cfg = self.config
    rngs = jax.random.split(rng, 2)
    if cfg.encoder == "clip":
      return {"clip": clip_lib.init_clip(rngs[0], self.clip_config, image_size, text_length)}
    encoder = m3ae_lib.init_m3ae_encoder(rngs[0], self.m3ae_config, image_size, text_length)
    if cfg.encoder == "bert":
      return {"vision": encoder, "bert": bert_lib.init_bert(rngs[1], self.bert_config, text_length + 2)}
    params = {"m3ae": encoder}
    if cfg.encoder == "film":
      layers = len(tfm.select_layers(self.m3ae_config.depth, cfg.selection))
      params["film"] = fusion.init_film(rngs[1], layers, self.m3ae_config.width)
    return params

  def __call__(self, params: dict, images: jax.Array, tokens: jax.Array, padding_mask: jax.Array) -> jax.Array:
    """-> float32 [B, feature_dim]."""
    cfg = self.config
    params = {name: p if self.component_trainable(name) else jax.lax.stop_gradient(p) for name, p in params.items()}
    text = cfg.use_instruction
    if cfg.encoder == "clip":
      return clip_lib.encode_multiscale(params["clip"], images, tokens if text else None, padding_mask,
                                        config=self.clip_config, selection=cfg.selection)
    m3ae_kwargs = dict(config=self.m3ae_config, selection=cfg.selection)
    if cfg.encoder == "bert":
      vision = m3ae_lib.encode_multiscale(params["vision"], images, None, None, **m3ae_kwargs)
      if not text:
        return vision
      words = bert_lib.encode_multiscale(
          params["bert"], tokens, padding_mask, config=self.bert_config, selection=cfg.selection)
      return jnp.concatenate([vision, words], axis=-1)
    if not text:
      return m3ae_lib.encode_multiscale(params["m3ae"], images, None, None, grid=cfg.grid, **m3ae_kwargs)
    if cfg.encoder == "m3ae":
      return m3ae_lib.encode_multiscale(params["m3ae"], images, tokens, padding_mask, grid=cfg.grid, **m3ae_kwargs)
    if cfg.encoder == "concat":
      return fusion.concat_multiscale(params["m3ae"], images, tokens, padding_mask, **m3ae_kwargs)
    return fusion.film_multiscale(params["film"], params["m3ae"], images, tokens, padding_mask, **m3ae_kwargs)

  def encode_cameras(self, params: dict, images: jax.Array, tokens: jax.Array, padding_mask: jax.Array) -> jax.Array:
    """Policy-shaped features: images [B, T, K, H, W, 3], tokens/padding [B, L] -> [B, T, K, feature_dim].

    The instruction is shared by every step and camera of a window.
    """
    batch, steps, cameras = images.shape[:3]
    repeat = lambda x: jnp.repeat(x, steps * cameras, axis=0)
    flat = self(params, images.reshape((-1,) + images.shape[3:]), repeat(tokens), repeat(padding_mask))
    return flat.reshape(batch, steps, cameras, -1)
