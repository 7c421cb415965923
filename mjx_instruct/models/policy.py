"""InstructRL's transformer policy and its behaviour-cloning loss.

Per timestep t the policy sees K + 5 tokens: the K camera features h_t^k (each [F] multi-scale encoder
features, one shared Linear to width d plus a learned camera embedding), the 4 proprio scalars o^P_t
(gripper open, left finger, right finger, episode time), each scalar through its own Linear 1 -> d,
and the previous action a_{t-1} (Linear 14 -> d over `action_features`: position, the 10 distinct
entries of q q^T for its quaternion q, gripper; all zeros at an episode's first step, which no real
action equals because its quaternion has unit norm). q and -q are one rotation and the loss accepts
either, so the policy's own previous action may come back with the other sign than the demos'; q q^T
is the same for both, where q itself would hand the policy an input it never saw in training. A
learned time embedding marks each step of the context (4 steps by default, so 4(K+5) tokens).

Causality is at timestep granularity: a token of step t attends to every token of steps <= t (the
tokens of one step see each other) and never to a later step. Steps with step_mask 0 (padding of
windows shorter than the context) are hidden from other steps as keys and excluded from the loss.
The action for step t is read from the mean of step t's output tokens.

Action layout (ACTION_LAYOUT): [x, y, z, qw, qx, qy, qz, gripper_open], quaternion scalar-first (MuJoCo
order), gripper_open in [0, 1] (1 = open). Shapes: B batch, T <= context steps, K cameras, F features.
"""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

from mjx_instruct.models import transformer as tfm

ACTION_LAYOUT = ("x", "y", "z", "qw", "qx", "qy", "qz", "gripper_open")
ACTION_DIM = len(ACTION_LAYOUT)
POSITION = slice(0, 3)
QUATERNION = slice(3, 7)
GRIPPER = slice(7, 8)
PROPRIO_LAYOUT = ("gripper_open", "left_finger", "right_finger", "timestep")


@dataclasses.dataclass(frozen=True)
class PolicyConfig:
  """Paper: context 4, K = 3 cameras (wrist, left/right shoulder). Width/depth/heads are not given
  in the paper; these defaults are ours."""

  num_cameras: int = 3
  context: int = 4
  width: int = 512
  depth: int = 4
  heads: int = 8
  mlp_ratio: int = 4
  proprio_dim: int = len(PROPRIO_LAYOUT)
  dtype: str = "float32"

  @property
  def tokens_per_step(self) -> int:
    return self.num_cameras + self.proprio_dim + 1


def step_causal_mask(num_steps: int, tokens_per_step: int, step_mask: jax.Array) -> jax.Array:
  """bool [B, 1, T*S, T*S]: query token of step i may see key token of step j iff j <= i and
  (step j is valid or j == i). The own-step exception keeps padded rows from being fully masked."""
  step_of = jnp.arange(num_steps * tokens_per_step) // tokens_per_step
  earlier_or_same = step_of[None, :] <= step_of[:, None]
  same = step_of[None, :] == step_of[:, None]
  key_valid = (step_mask > 0.5)[:, step_of]
  return (earlier_or_same[None] & (key_valid[:, None, :] | same[None]))[:, None]


class InstructRLPolicy(nn.Module):
  """__call__(features [B,T,K,F], proprio [B,T,4], prev_actions [B,T,8], step_mask [B,T]) -> actions [B,T,8].

  Output quaternions have unit norm; gripper_open is a sigmoid in (0, 1).
  """

  config: PolicyConfig

  @nn.compact
  def __call__(
      self, features: jax.Array, proprio: jax.Array, prev_actions: jax.Array, step_mask: jax.Array
  ) -> jax.Array:
    cfg = self.config
    dtype = jnp.dtype(cfg.dtype)
    batch, steps, cameras, _ = features.shape
    if cameras != cfg.num_cameras or steps > cfg.context:
      raise ValueError(f"features {features.shape}: expected K={cfg.num_cameras} cameras and T <= {cfg.context}")
    init = nn.initializers.normal(0.02)
    camera_tokens = nn.Dense(cfg.width, dtype=dtype, name="camera_proj")(features)
    camera_tokens = camera_tokens + self.param("camera_embed", init, (cfg.num_cameras, cfg.width)).astype(dtype)
    # One Linear(1 -> d) per proprio scalar: token_i = o_i * w_i + b_i.
    proprio_w = self.param("proprio_kernel", nn.initializers.lecun_normal(), (cfg.proprio_dim, cfg.width))
    proprio_b = self.param("proprio_bias", nn.initializers.zeros, (cfg.proprio_dim, cfg.width))
    proprio_tokens = (proprio[..., None] * proprio_w + proprio_b).astype(dtype)
    action_tokens = nn.Dense(cfg.width, dtype=dtype, name="action_proj")(action_features(prev_actions))[:, :, None]
    tokens = jnp.concatenate([camera_tokens, proprio_tokens, action_tokens], axis=2)  # [B, T, S, d]
    tokens = tokens + self.param("token_type_embed", init, (cfg.tokens_per_step, cfg.width)).astype(dtype)
    tokens = tokens + self.param("time_embed", init, (cfg.context, cfg.width))[:steps, None].astype(dtype)
    sequence = tokens.reshape(batch, steps * cfg.tokens_per_step, cfg.width)
    mask = step_causal_mask(steps, cfg.tokens_per_step, step_mask)
    out, _ = tfm.Encoder(cfg.width, cfg.depth, cfg.heads, cfg.mlp_ratio, dtype, name="transformer")(sequence, mask)
    per_step = jnp.mean(out.reshape(batch, steps, cfg.tokens_per_step, cfg.width).astype(jnp.float32), axis=2)
    raw = nn.Dense(ACTION_DIM, dtype=jnp.float32, name="action_head")(per_step)
    quaternion = raw[..., QUATERNION]
    quaternion = quaternion / jnp.maximum(jnp.linalg.norm(quaternion, axis=-1, keepdims=True), 1e-6)
    return jnp.concatenate([raw[..., POSITION], quaternion, jax.nn.sigmoid(raw[..., GRIPPER])], axis=-1)


def action_features(actions: jax.Array) -> jax.Array:
  """[..., 8] actions -> [..., 14]: position, the upper triangle of q q^T (the same for q and -q, zero
  for q = 0, continuous, and it determines the rotation), gripper."""
  q = actions[..., QUATERNION]
  rows, columns = np.triu_indices(4)
  outer = q[..., rows] * q[..., columns]
  return jnp.concatenate([actions[..., POSITION], outer, actions[..., GRIPPER]], axis=-1)


def bc_loss(predicted: jax.Array, target: jax.Array, step_mask: jax.Array) -> tuple[jax.Array, dict[str, jax.Array]]:
  """The paper's loss: (1/|B|) sum_b sum_{valid t} MSE(a_t, a*_t), MSE = mean over the 8 action dims.

  The quaternion term uses min(|q - q*|^2, |q + q*|^2), so either sign of the target is right.
  predicted/target [B, T, 8], step_mask [B, T] (1 = valid). Returns (loss, per-part metrics).
  """
  mask = step_mask.astype(jnp.float32)
  position_sq = jnp.sum(jnp.square(predicted[..., POSITION] - target[..., POSITION]), axis=-1)
  q, q_target = predicted[..., QUATERNION], target[..., QUATERNION]
  quaternion_sq = jnp.minimum(jnp.sum(jnp.square(q - q_target), -1), jnp.sum(jnp.square(q + q_target), -1))
  gripper_sq = jnp.square(predicted[..., 7] - target[..., 7])
  per_step = (position_sq + quaternion_sq + gripper_sq) / ACTION_DIM
  per_batch = lambda x: jnp.sum(x * mask) / predicted.shape[0]
  return per_batch(per_step), {
      "position_sq": per_batch(position_sq),
      "quaternion_sq": per_batch(quaternion_sq),
      "gripper_sq": per_batch(gripper_sq),
  }


def init_policy(rng: jax.Array, config: PolicyConfig, feature_dim: int) -> dict:
  steps = config.context
  features = jnp.zeros((1, steps, config.num_cameras, feature_dim))
  proprio = jnp.zeros((1, steps, config.proprio_dim))
  actions = jnp.zeros((1, steps, ACTION_DIM))
  return InstructRLPolicy(config).init(rng, features, proprio, actions, jnp.ones((1, steps)))["params"]


def make_policy_optimizer(learning_rate: float = 5e-4, weight_decay: float = 5e-5):
  """The paper's optimiser: AdamW, lr 5e-4, weight decay 5e-5."""
  return optax.adamw(learning_rate, weight_decay=weight_decay)


def make_policy_train_step(config: PolicyConfig, optimizer):
  """Pure BC step (params, opt_state, batch) -> (params, opt_state, metrics); jit it yourself.

  batch: features [B,T,K,F], proprio [B,T,4], prev_actions [B,T,8], actions [B,T,8], step_mask [B,T].
  """
  model = InstructRLPolicy(config)

  def loss_fn(params, batch):
    inputs = (batch["features"], batch["proprio"], batch["prev_actions"], batch["step_mask"])
    predicted = model.apply({"params": params}, *inputs)
    loss, metrics = bc_loss(predicted, batch["actions"], batch["step_mask"])
    return loss, dict(metrics, loss=loss)

  def step(params, opt_state, batch):
    (_, metrics), grads = jax.value_and_grad(loss_fn, has_aux=True)(params, batch)
    updates, opt_state = optimizer.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state, dict(metrics, grad_norm=tfm.global_norm(grads))

  return step
