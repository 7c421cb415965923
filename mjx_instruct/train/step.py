"""The behaviour-cloning train state, optimiser and the pure train / validation steps.

Batch (global, sharded over the "data" axis by the caller):
  features  float32 [B, T, K, F]        (cached frozen-encoder features)   or
  images    uint8   [B, T, K, H, W, 3]  + tokens int32 [B, L] + padding_mask float32 [B, L]
  proprio float32 [B, T, 4], prev_actions/actions float32 [B, T, 8], step_mask float32 [B, T]
Windows are right-aligned: slot T-1 is the step whose action is predicted last, padding slots
(step_mask 0) come first. The loss is the paper's (models.policy.bc_loss): a sum over valid steps,
mean over the global batch, so the gradient is the same for any number of devices.

Randomness (RGB jitter) is keyed by (seed, step), never carried in the state: a resumed run draws
the same numbers as an uninterrupted one.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from mjx_instruct.data import augment
from mjx_instruct.models import policy as policy_lib
from mjx_instruct.models import pretrain as pretrain_lib
from mjx_instruct.models import transformer as tfm
from mjx_instruct.train.config import OptimConfig, TrainConfig
from mjx_instruct.train.model import BCModel


def step_inputs(batch: dict) -> dict:
  """The keys a train/eval step reads (the loader's bookkeeping ids stay on the host)."""
  keys = ["proprio", "prev_actions", "actions", "step_mask"]
  for data in ("features", "table_rows"):
    if data in batch:
      return {k: batch[k] for k in keys + [data]}
  return {k: batch[k] for k in keys + ["images", "tokens", "padding_mask"]}


def with_feature_table(step_fn):
  """A (state, batch) step -> a (state, batch, table) step for batches that carry "table_rows" int32 [B, T]
  into a device-resident feature table [R, K, F] (row -1: before the episode start, zero features)
  instead of the features themselves: cached features then cross to the device once, not every step."""

  def step(state, batch, table):
    rows = batch["table_rows"]
    features = jnp.take(table, jnp.maximum(rows, 0), axis=0) * (rows >= 0)[..., None, None].astype(table.dtype)
    return step_fn(state, dict({k: v for k, v in batch.items() if k != "table_rows"}, features=features))

  return step


@struct.dataclass
class TrainState:
  step: jax.Array      # int32 (): optimiser steps taken
  params: dict         # trainable: {"policy", "encoder"}
  frozen: dict         # {"encoder": frozen components}; saved with the weights so a checkpoint is self-contained
  opt_state: Any


def learning_rate_schedule(config: OptimConfig, steps: int) -> optax.Schedule:
  if not 0 <= config.warmup_steps < steps:
    raise ValueError(f"optim.warmup_steps={config.warmup_steps} must be in [0, steps={steps}); "
                     "override optim.warmup_steps")
  return optax.warmup_cosine_decay_schedule(0.0, config.learning_rate, config.warmup_steps, steps,
                                            config.learning_rate * config.end_lr_fraction)


def make_optimizer(config: OptimConfig, steps: int) -> optax.GradientTransformation:
  """AdamW (weight decay on Dense kernels only), warm-up + cosine, optional global-norm clipping."""
  adamw = optax.adamw(learning_rate_schedule(config, steps), b1=config.b1, b2=config.b2,
                      weight_decay=config.weight_decay, mask=pretrain_lib.decay_mask)
  if config.clip_grad_norm <= 0:
    return adamw
  return optax.chain(optax.clip_by_global_norm(config.clip_grad_norm), adamw)


def init_state(model: BCModel, optimizer: optax.GradientTransformation, rng: jax.Array,
               encoder_params: dict | None = None) -> TrainState:
  trainable, frozen = model.init(rng, encoder_params)
  return TrainState(step=jnp.int32(0), params=trainable, frozen=frozen, opt_state=optimizer.init(trainable))


def window_features(model: BCModel, params: dict, frozen: dict, batch: dict, rng: jax.Array | None) -> jax.Array:
  """[B, T, K, F] features of a batch: cached ones, or images (jittered when rng is given) encoded."""
  if "features" in batch:
    return batch["features"]
  images = batch["images"]
  if rng is not None and model.config.jitter_enabled:
    # One jitter per (window, camera), shared over the history, as a lighting change would be.
    images = augment.rgb_jitter(rng, images, model.config.jitter, shared_axes=(1,))
  return model.features(BCModel.encoder_params(params, frozen), images, batch["tokens"], batch["padding_mask"])


def _loss(model: BCModel, params: dict, frozen: dict, batch: dict, rng: jax.Array | None):
  features = window_features(model, params, frozen, batch, rng)
  predicted = model.actions(params["policy"], features, batch["proprio"], batch["prev_actions"], batch["step_mask"])
  loss, metrics = policy_lib.bc_loss(predicted, batch["actions"], batch["step_mask"])
  position_error = jnp.linalg.norm(predicted[..., :3] - batch["actions"][..., :3], axis=-1)
  valid = batch["step_mask"]
  metrics["position_error"] = jnp.sum(position_error * valid) / jnp.maximum(jnp.sum(valid), 1.0)
  return loss, dict(metrics, loss=loss)


def make_train_step(model: BCModel, optimizer: optax.GradientTransformation, config: TrainConfig):
  """(state, batch) -> (state, metrics). A non-finite loss or gradient leaves the state unchanged
  (metrics["all_finite"] = 0) so a saved checkpoint is never poisoned; the host loop stops on it."""
  schedule = learning_rate_schedule(config.optim, config.steps)

  def step(state: TrainState, batch: dict):
    rng = jax.random.fold_in(jax.random.key(config.seed), state.step)
    grad_fn = jax.value_and_grad(lambda p: _loss(model, p, state.frozen, batch, rng), has_aux=True)
    (_, metrics), grads = grad_fn(state.params)
    updates, opt_state = optimizer.update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, updates)
    finite = jnp.isfinite(metrics["loss"]) & jnp.all(jnp.asarray([jnp.all(jnp.isfinite(g))
                                                                   for g in jax.tree.leaves(grads)]))
    keep = lambda new, old: jax.tree.map(lambda n, o: jnp.where(finite, n, o), new, old)
    new_state = TrainState(step=state.step + 1, params=keep(params, state.params), frozen=state.frozen,
                           opt_state=keep(opt_state, state.opt_state))
    metrics = dict(metrics, grad_norm=tfm.global_norm(grads), learning_rate=schedule(state.step),
                   all_finite=finite.astype(jnp.float32))
    return new_state, metrics

  return step


def make_eval_step(model: BCModel):
  """(state, batch) -> sums over the batch for the validation loss; rows whose step_mask is all zero
  (padding of a last, partial batch) count for nothing. finish_validation turns sums into means."""

  def step(state: TrainState, batch: dict):
    features = window_features(model, state.params, state.frozen, batch, None)
    predicted = model.actions(state.params["policy"], features, batch["proprio"], batch["prev_actions"],
                              batch["step_mask"])
    windows = batch["step_mask"].shape[0]
    loss, parts = policy_lib.bc_loss(predicted, batch["actions"], batch["step_mask"])
    valid = batch["step_mask"]
    error = jnp.linalg.norm(predicted[..., :3] - batch["actions"][..., :3], axis=-1)
    sums = {f"{k}_sum": v * windows for k, v in dict(parts, loss=loss).items()}
    return dict(sums, position_error_sum=jnp.sum(error * valid), valid_steps=jnp.sum(valid),
                windows=jnp.sum(jnp.any(valid > 0, axis=-1).astype(jnp.float32)))

  return step


def finish_validation(sums: dict) -> dict[str, float]:
  """Summed eval-step outputs (host floats) -> {"val_loss", "val_position_sq", ..., "val_position_error"}."""
  windows = max(sums["windows"], 1.0)
  out = {f"val_{k[:-4]}": v / windows for k, v in sums.items() if k.endswith("_sum") and k != "position_error_sum"}
  out["val_position_error"] = sums["position_error_sum"] / max(sums["valid_steps"], 1.0)
  return out
