"""The agent as training and evaluation both see it: FeatureEncoder + InstructRL policy.

Parameters are split in two pytrees so the optimiser only ever touches what learns:
  trainable = {"policy": ..., "encoder": {components that learn}}   (FiLM layers, BERT-RL's vision
              tower, everything when finetune=True or pretrained=False)
  frozen    = {"encoder": {components that never change}}
A frozen encoder's features depend on nothing trainable, so training can cache them per dataset.

Shapes: B batch, T window steps (<= policy.context), K cameras, F = encoder.feature_dim.
"""

from __future__ import annotations

import dataclasses
import os

import jax
import jax.numpy as jnp

from mjx_instruct.models import features as features_lib
from mjx_instruct.models import policy as policy_lib
from mjx_instruct.train.config import TrainConfig


def load_encoder_params(path: str) -> dict:
  """Encoder component dict ({"m3ae": ...}, ...) from an Orbax pytree directory or an encoder
  pretraining run (mjx_instruct/train/pretrain_encoder.py)."""
  import orbax.checkpoint as ocp
  from mjx_instruct.train import pretrain_encoder
  path = os.path.abspath(path)
  run_dir = os.path.dirname(path) if os.path.basename(path) == pretrain_encoder.ENCODER_DIR else path
  if os.path.exists(os.path.join(run_dir, pretrain_encoder.CONFIG_FILE)):  # the run, or its encoder/ folder
    return pretrain_encoder.load_encoder(run_dir)[1]
  if not os.path.isdir(path):
    raise ValueError(f"encoder.checkpoint {path!r} does not exist; point it at an encoder pretraining run "
                     "or an Orbax pytree of encoder parameters, or leave it empty for random init")
  return ocp.StandardCheckpointer().restore(path)


def _leaf_shapes(tree) -> dict[str, tuple[int, ...]]:
  return {jax.tree_util.keystr(path): tuple(leaf.shape) for path, leaf in jax.tree_util.tree_leaves_with_path(tree)}


def check_encoder_components(loaded: dict, expected: dict) -> None:
  """Loaded encoder components must be some of this encoder's, with its parameter names and shapes."""
  unknown = sorted(set(loaded) - set(expected))
  if unknown:
    raise ValueError(f"encoder.checkpoint holds {unknown[:4]}{'...' if len(unknown) > 4 else ''}, not components "
                     f"of this encoder ({sorted(expected)}); point it at an encoder pretraining run (the folder "
                     "with pretrain_config.json) or an Orbax pytree of the component dict, e.g. {'m3ae': params}")
  for name, params in loaded.items():
    got, want = _leaf_shapes(params), _leaf_shapes(expected[name])
    if got != want:
      diff = sorted(k for k in set(got) | set(want) if got.get(k) != want.get(k))
      raise ValueError(f"encoder.checkpoint's {name!r} does not match the configured encoder at {diff[:3]} "
                       f"(checkpoint {[got.get(k) for k in diff[:3]]}, config {[want.get(k) for k in diff[:3]]}); "
                       "set encoder.width/depth/heads/patch_size and text_length to the pretraining run's")


@dataclasses.dataclass(frozen=True)
class BCModel:
  """Build with BCModel.create(config, image_size)."""

  config: TrainConfig          # compute dtype already pushed into the model configs
  image_size: int
  encoder: features_lib.FeatureEncoder
  policy: policy_lib.InstructRLPolicy

  @classmethod
  def create(cls, config: TrainConfig, image_size: int) -> "BCModel":
    config = config.with_dtype()
    encoder = features_lib.FeatureEncoder(config.encoder.features, **config.encoder.model_overrides())
    return cls(config, image_size, encoder, policy_lib.InstructRLPolicy(config.policy))

  @property
  def feature_dim(self) -> int:
    return self.encoder.feature_dim

  @property
  def caches_features(self) -> bool:
    """True when training reads precomputed features instead of images."""
    return not self.encoder.trainable and self.config.encoder.cache_features

  def component_trainable(self, name: str) -> bool:
    return self.encoder.component_trainable(name)

  def init(self, rng: jax.Array, encoder_params: dict | None = None) -> tuple[dict, dict]:
    """-> (trainable, frozen). encoder_params (e.g. pretrained components) replace those of the random init."""
    rng_encoder, rng_policy = jax.random.split(rng)
    random_init = self.encoder.init(rng_encoder, self.image_size, self.config.encoder.text_length)
    check_encoder_components(encoder_params or {}, random_init)
    encoder_params = {**random_init, **(encoder_params or {})}
    policy = policy_lib.init_policy(rng_policy, self.config.policy, self.feature_dim)
    learn = {k: v for k, v in encoder_params.items() if self.component_trainable(k)}
    fixed = {k: v for k, v in encoder_params.items() if not self.component_trainable(k)}
    return {"policy": policy, "encoder": learn}, {"encoder": fixed}

  def pretrained_components(self) -> dict:
    """Encoder components loaded from files (host side): encoder.checkpoint's, plus, for BERT-RL, the shipped
    MiniLM-L6 weights as its text tower unless the checkpoint brings one."""
    cfg = self.config.encoder
    loaded = dict(load_encoder_params(cfg.checkpoint)) if cfg.checkpoint else {}
    if cfg.features.encoder == "bert" and cfg.features.pretrained and "bert" not in loaded:
      from mjx_instruct.data.tokenizer import default_model_dir
      from mjx_instruct.models import weights
      _, loaded["bert"] = weights.load_bert_safetensors(default_model_dir() / "model.safetensors",
                                                        self.encoder.bert_config)
    return loaded

  def initial_params(self, rng: jax.Array) -> tuple[dict, dict]:
    """init() with the pretrained components."""
    return jax.jit(self.init)(rng, self.pretrained_components())

  @staticmethod
  def encoder_params(trainable: dict, frozen: dict) -> dict:
    return {**frozen["encoder"], **trainable["encoder"]}

  def features(self, encoder_params: dict, images: jax.Array, tokens: jax.Array, padding_mask: jax.Array) -> jax.Array:
    """uint8 [B, T, K, H, W, 3], tokens/padding [B, L] -> float32 [B, T, K, F]."""
    return self.encoder.encode_cameras(encoder_params, images, tokens, padding_mask)

  def actions(self, policy_params: dict, features: jax.Array, proprio: jax.Array, prev_actions: jax.Array,
              step_mask: jax.Array) -> jax.Array:
    """features [B, T, K, F], proprio [B, T, 4], prev_actions [B, T, 8], step_mask [B, T] -> [B, T, 8]."""
    return self.policy.apply({"params": policy_params}, features.astype(jnp.float32), proprio, prev_actions,
                             step_mask)
