"""Pretraining objectives (M3AE masked modelling, CLIP contrastive) and a generic train step/loop.

Data contract (what the simulator-side caption generator must yield):
  paired batches:    (images uint8 [B, H, W, 3], tokens int32 [B, L], padding_mask float32 [B, L])
  text-only batches: (tokens int32 [B', L'], padding_mask float32 [B', L'])     (M3AE only)
Padding masks are 1.0 at padding. Shapes must stay fixed across batches (each new shape recompiles).

M3AE loss = image_loss_weight * MSE(masked patches) + text_loss_weight * CE(masked tokens)
          + text_only_loss_weight * CE(masked tokens of text-only data)     (1.0 / 0.5 / 0.1)
          [+ contrastive_loss_weight * InfoNCE(image alone, caption alone)]  (ours, off by default)
Optimiser defaults follow M3AE: AdamW b2 0.95, weight decay 0.05 on Dense kernels only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from mjx_instruct.models import clip as clip_lib
from mjx_instruct.models import m3ae as m3ae_lib
from mjx_instruct.models import transformer as tfm

Params = Any
Metrics = dict[str, jax.Array]


class Objective(NamedTuple):
  """init(rng, batch) -> params; loss(params, batch, rng) -> (scalar loss, metrics)."""

  init: Callable[[jax.Array, dict], Params]
  loss: Callable[[Params, dict, jax.Array], tuple[jax.Array, Metrics]]


@dataclasses.dataclass(frozen=True)
class OptimizerConfig:
  learning_rate: float = 1.5e-4
  warmup_steps: int = 0
  total_steps: int = 0  # > 0: cosine decay to end_learning_rate over this many steps
  end_learning_rate: float = 0.0
  weight_decay: float = 0.05
  b1: float = 0.9
  b2: float = 0.95
  clip_grad_norm: float | None = None


def decay_mask(params: Params) -> Params:
  """Weight decay on Dense kernels only: not on biases, norms, embeddings, cls/type/mask tokens."""
  return jax.tree_util.tree_map_with_path(lambda path, _: getattr(path[-1], "key", None) == "kernel", params)


def make_optimizer(config: OptimizerConfig) -> optax.GradientTransformation:
  if config.total_steps > 0:
    schedule = optax.warmup_cosine_decay_schedule(
        0.0, config.learning_rate, config.warmup_steps, config.total_steps, config.end_learning_rate)
  elif config.warmup_steps > 0:
    schedule = optax.linear_schedule(0.0, config.learning_rate, config.warmup_steps)
  else:
    schedule = config.learning_rate
  adamw = optax.adamw(schedule, b1=config.b1, b2=config.b2, weight_decay=config.weight_decay, mask=decay_mask)
  if config.clip_grad_norm is None:
    return adamw
  return optax.chain(optax.clip_by_global_norm(config.clip_grad_norm), adamw)


def masked_patch_mse(pixels: jax.Array, target: jax.Array, masked: jax.Array) -> jax.Array:
  """Per-example mean over masked patches of the per-patch MSE, averaged over the batch."""
  per_patch = jnp.mean(jnp.square(pixels - target), axis=-1)
  per_example = jnp.sum(per_patch * masked, axis=-1) / jnp.maximum(jnp.sum(masked, axis=-1), 1.0)
  return jnp.mean(per_example)


def masked_token_cross_entropy(logits: jax.Array, tokens: jax.Array, weights: jax.Array) -> tuple[jax.Array, jax.Array]:
  """Per-example mean CE over weighted positions, averaged over the batch (M3AE's normalisation).

  Examples with no weighted positions contribute 0. Returns (loss, accuracy).
  """
  log_probs = jax.nn.log_softmax(logits.astype(jnp.float32), axis=-1)
  token_log_prob = jnp.take_along_axis(log_probs, tokens[..., None], axis=-1)[..., 0]
  count = jnp.maximum(jnp.sum(weights, axis=-1), 1e-5)
  loss = -jnp.mean(jnp.sum(token_log_prob * weights, axis=-1) / count)
  correct = (jnp.argmax(logits, axis=-1) == tokens).astype(jnp.float32)
  return loss, jnp.mean(jnp.sum(correct * weights, axis=-1) / count)


def corpus_vocabulary(*token_arrays: np.ndarray) -> np.ndarray:
  """The sorted distinct token ids of a corpus (int32 [V]), for m3ae_objective's `vocabulary`."""
  return np.unique(np.concatenate([np.asarray(t).ravel() for t in token_arrays])).astype(np.int32)


def m3ae_objective(config: m3ae_lib.M3AEConfig, vocabulary: np.ndarray | None = None) -> Objective:
  """Batch keys: images, tokens, padding_mask and optionally text_tokens, text_padding_mask.

  vocabulary: the token ids the data can hold (`corpus_vocabulary`); the text terms are then a
  softmax over those ids only (the same targets; the tokens that never occur drop out of the
  normaliser), which makes the text head ~30x cheaper. Every token of every batch must be in it: a
  token outside it makes the loss NaN (so the training loop stops) and metrics["tokens_outside_vocabulary"]
  counts them. None: a softmax over the whole vocabulary, as M3AE.
  """
  model = m3ae_lib.M3AE(config)
  if vocabulary is None:
    compact = targets = None
  else:
    vocabulary = np.asarray(vocabulary, np.int32)
    index = np.full(config.vocab_size, -1, np.int32)
    index[vocabulary] = np.arange(len(vocabulary), dtype=np.int32)
    compact = jnp.asarray(vocabulary)
    targets = jnp.asarray(index)

  def target(tokens):
    """-> (softmax column of each token, how many tokens have none)."""
    if targets is None:
      return tokens, jnp.zeros((), jnp.int32)
    columns = targets[tokens]
    return jnp.maximum(columns, 0), jnp.sum(columns < 0)

  def init(rng, batch):
    params_rng, masking_rng = jax.random.split(rng)
    return model.init({"params": params_rng, "masking": masking_rng},
                      batch["images"][:1], batch["tokens"][:1], batch["padding_mask"][:1])["params"]

  def loss(params, batch, rng):
    paired_rng, text_rng = jax.random.split(rng)
    out = model.apply({"params": params}, batch["images"], batch["tokens"], batch["padding_mask"], compact,
                      rngs={"masking": paired_rng})
    image_loss = masked_patch_mse(out["pixels"], out["target_pixels"], out["image_masked"])
    text_weights = out["text_masked"] * (1.0 - batch["padding_mask"])
    text_targets, outside = target(batch["tokens"])
    text_loss, text_accuracy = masked_token_cross_entropy(out["logits"], text_targets, text_weights)
    total = config.image_loss_weight * image_loss + config.text_loss_weight * text_loss
    metrics = {"image_loss": image_loss, "text_loss": text_loss, "text_accuracy": text_accuracy}
    if "text_tokens" in batch:
      text_out = model.apply({"params": params}, None, batch["text_tokens"], batch["text_padding_mask"], compact,
                             rngs={"masking": text_rng})
      weights = text_out["text_masked"] * (1.0 - batch["text_padding_mask"])
      text_only_targets, text_only_outside = target(batch["text_tokens"])
      text_only_loss, text_only_accuracy = masked_token_cross_entropy(text_out["logits"], text_only_targets, weights)
      total = total + config.text_only_loss_weight * text_only_loss
      outside = outside + text_only_outside
      metrics.update(text_only_loss=text_only_loss, text_only_accuracy=text_only_accuracy)
    if "image_embedding" in out:
      contrastive_loss, contrastive = clip_lib.contrastive_loss(
          out["image_embedding"], out["text_embedding"], out["logit_scale"], batch["tokens"], batch["padding_mask"])
      total = total + config.contrastive_loss_weight * contrastive_loss
      metrics.update(contrastive_loss=contrastive_loss, contrastive_accuracy=contrastive["accuracy"])
    # A target outside the softmax's columns would silently train the wrong token.
    total = jnp.where(outside > 0, jnp.nan, total)
    metrics.update(loss=total, tokens_outside_vocabulary=outside.astype(jnp.float32))
    return total, metrics

  return Objective(init, loss)


def clip_objective(config: clip_lib.CLIPConfig) -> Objective:
  """Symmetric InfoNCE on paired batches (text-only batches are ignored)."""
  model = clip_lib.CLIP(config)

  def init(rng, batch):
    return model.init(rng, batch["images"][:1], batch["tokens"][:1], batch["padding_mask"][:1])["params"]

  def loss(params, batch, rng):
    del rng  # deterministic objective
    inputs = (batch["images"], batch["tokens"], batch["padding_mask"])
    image_emb, text_emb, logit_scale = model.apply({"params": params}, *inputs)
    value, metrics = clip_lib.contrastive_loss(image_emb, text_emb, logit_scale, batch["tokens"], batch["padding_mask"])
    return value, dict(metrics, loss=value)

  return Objective(init, loss)


def make_train_step(objective: Objective, optimizer: optax.GradientTransformation):
  """Pure step (params, opt_state, batch, rng) -> (params, opt_state, metrics); jit it yourself.

  metrics also holds grad_norm and all_finite (1.0 when the loss and every gradient are finite).
  """

  def step(params, opt_state, batch, rng):
    (_, metrics), grads = jax.value_and_grad(objective.loss, has_aux=True)(params, batch, rng)
    updates, opt_state = optimizer.update(grads, opt_state, params)
    params = optax.apply_updates(params, updates)
    checks = [jnp.all(jnp.isfinite(g)) for g in jax.tree.leaves(grads)] + [jnp.isfinite(metrics["loss"])]
    finite = jnp.all(jnp.asarray(checks))
    metrics = dict(metrics, grad_norm=tfm.global_norm(grads), all_finite=finite.astype(jnp.float32))
    return params, opt_state, metrics

  return step


def batch_dict(paired: tuple, text: tuple | None = None) -> dict:
  """Iterator tuples -> the batch dict the objectives read."""
  images, tokens, padding_mask = paired
  batch = {"images": np.asarray(images), "tokens": np.asarray(tokens, np.int32),
           "padding_mask": np.asarray(padding_mask, np.float32)}
  if text is not None:
    batch["text_tokens"] = np.asarray(text[0], np.int32)
    batch["text_padding_mask"] = np.asarray(text[1], np.float32)
  return batch


def pretrain(
    objective: Objective,
    optimizer: optax.GradientTransformation,
    paired_batches: Iterator[tuple],
    num_steps: int,
    rng: jax.Array,
    text_batches: Iterator[tuple] | None = None,
    params: Params | None = None,
    opt_state: Any = None,
    on_step: Callable[[int, Params, Any, dict[str, float]], None] | None = None,
    log_every: int = 1,
) -> tuple[Params, Any, list[dict[str, float]]]:
  """Runs `num_steps` jitted steps; initialises params/opt_state from the first batch if not given.

  Given params/opt_state are donated to the step (their buffers are reused): keep only the returned ones.

  on_step(step, params, opt_state, metrics) is called every `log_every` steps (log, checkpoint there);
  metrics are host floats. Returns (params, opt_state, logged metrics). Raises FloatingPointError
  as soon as a logged step reports a non-finite loss or gradient.
  """
  step_fn = jax.jit(make_train_step(objective, optimizer), donate_argnums=(0, 1))
  init_rng, rng = jax.random.split(rng)
  history = []
  for step in range(num_steps):
    batch = batch_dict(next(paired_batches), None if text_batches is None else next(text_batches))
    if params is None:
      params = objective.init(init_rng, batch)
    if opt_state is None:
      opt_state = optimizer.init(params)
    params, opt_state, metrics = step_fn(params, opt_state, batch, jax.random.fold_in(rng, step))
    if (step + 1) % log_every == 0 or step + 1 == num_steps:
      host = {k: float(v) for k, v in jax.device_get(metrics).items()}
      host["step"] = step + 1
      if host["all_finite"] < 1.0:
        raise FloatingPointError(f"non-finite loss or gradient at step {step + 1}: {host}")
      history.append(host)
      if on_step is not None:
        on_step(step + 1, params, opt_state, host)
  return params, opt_state, history
