"""Closed-loop evaluation: whole episodes inside one jit per task, batched and sharded over devices.

One compiled function per task runs a chunk of C episodes: reset C envs (episode e gets variation
e mod V, so variations are balanced), look up each episode's instruction tokens in a table built
once outside jit, then `lax.scan` over the task's max_steps macro steps: the agent turns the
observation into an action (render -> encode -> policy over its history window), the env executes
the macro step with IK and checks success. Finished episodes stay frozen. The chunk's leading axis
is sharded over the mesh's "data" axis, so D devices each run C/D episodes.

Agents share one interface (init(num_envs) -> carry; act(params, carry, state, tokens, padding, rng)
-> (actions [N, 8], carry)): the learned policy, the task's scripted expert (sanity: ~100%) and a
random policy (floor).

The learned policy's history window is built exactly like training windows (train/data_source.py):
rolling buffers of the last h steps' features, proprio and previous actions, right-aligned (slot h-1
= now), step_mask 0 for slots before the episode began, previous action zeros at the first step.
"""

from __future__ import annotations

import dataclasses
import time
import zlib
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.sharding import Mesh

from mjx_instruct.data.tokenizer import Tokenizer
from mjx_instruct.sim import transforms
from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks import env as env_lib
from mjx_instruct.tasks.base import TOP_DOWN
from mjx_instruct.train import parallel
from mjx_instruct.train.model import BCModel

# Random-policy targets: the arm's top-down workspace in front of the base (tasks spawn inside it).
RANDOM_LOW = (0.0, -0.3, TABLE_Z + 0.02)
RANDOM_HIGH = (0.4, 0.3, TABLE_Z + 0.45)


class Agent(NamedTuple):
  """init(num_envs) -> carry; act(params, carry, state, tokens [N,L], padding [N,L], rng) -> (actions [N,8], carry).
  needs_images: whether observations must be rendered; reads_instructions: whether act uses the tokens."""

  init: Callable[[int], Any]
  act: Callable[..., tuple[jax.Array, Any]]
  needs_images: bool
  reads_instructions: bool = True


def scripted_agent() -> Agent:
  """The task's scripted expert, with probability eps (params: float32 scalar) replaced per step by a
  random action: eps = 0 is the expert (sanity: ~100%), eps = 1 a random policy (the floor), values in
  between a noisy expert. One compiled rollout serves all of them.

  Random actions: uniform targets in the workspace, top-down with a random yaw, gripper open or
  closed at random."""
  low, high = jnp.asarray(RANDOM_LOW), jnp.asarray(RANDOM_HIGH)

  def act(eps, carry, state, tokens, padding, rng):
    plan = state.info["expert_actions"]                       # [N, max_steps, 8]
    n = plan.shape[0]
    t = jnp.clip(state.info["step"], 0, plan.shape[1] - 1)
    expert = jnp.take_along_axis(plan, t[:, None, None], axis=1)[:, 0]
    rng_pos, rng_yaw, rng_grip, rng_pick = jax.random.split(rng, 4)
    pos = jax.random.uniform(rng_pos, (n, 3), minval=low, maxval=high)
    yaw = jax.random.uniform(rng_yaw, (n,), minval=-jnp.pi, maxval=jnp.pi)
    quat = jax.vmap(lambda y: transforms.quat_mul(transforms.yaw_quat(y), jnp.asarray(TOP_DOWN)))(yaw)
    grip = jax.random.bernoulli(rng_grip, 0.5, (n, 1)).astype(jnp.float32)
    random = jnp.concatenate([pos, quat, grip], axis=1)
    pick_random = jax.random.uniform(rng_pick, (n, 1)) < eps
    return jnp.where(pick_random, random, expert), carry

  return Agent(init=lambda n: (), act=act, needs_images=False, reads_instructions=False)


EXPERT_EPS, RANDOM_EPS = 0.0, 1.0


def with_scripted(agent: Agent) -> Agent:
  """`agent` that can also act as scripted_agent: params = (agent params, mode), mode float32 < 0 runs
  `agent`, mode = eps in [0, 1] the noisy expert. The policy, the expert and a random policy then share
  one compiled rollout per task (compiling costs more than the extra rendering and encoding)."""
  scripted = scripted_agent()

  def act(params, carry, state, tokens, padding, rng):
    inner, mode = params
    actions, carry = agent.act(inner, carry, state, tokens, padding, rng)
    reference, _ = scripted.act(jnp.maximum(mode, 0.0), (), state, tokens, padding, rng)
    return jnp.where(mode < 0, actions, reference), carry

  return agent._replace(act=act)


POLICY_MODE = -1.0


@struct.dataclass
class History:
  """Right-aligned rolling window of the last h steps (slot h-1 = current)."""
  features: jax.Array       # [N, h, K, F]
  proprio: jax.Array        # [N, h, 4]
  prev_actions: jax.Array   # [N, h, 8]
  step_mask: jax.Array      # [N, h]
  last_action: jax.Array    # [N, 8] the action taken at the previous step (zeros before the first)


def _push(buffer: jax.Array, value: jax.Array) -> jax.Array:
  return jnp.concatenate([buffer[:, 1:], value[:, None].astype(buffer.dtype)], axis=1)


def policy_agent(model: BCModel, cameras: tuple[str, ...]) -> Agent:
  """The trained agent; params = (trainable, frozen) from a TrainState."""
  cfg = model.config.policy
  if len(cameras) != cfg.num_cameras:
    raise ValueError(f"policy expects {cfg.num_cameras} cameras, got {cameras}")

  def init(n):
    h = cfg.context
    return History(features=jnp.zeros((n, h, cfg.num_cameras, model.feature_dim)),
                   proprio=jnp.zeros((n, h, cfg.proprio_dim)), prev_actions=jnp.zeros((n, h, 8)),
                   step_mask=jnp.zeros((n, h)), last_action=jnp.zeros((n, 8)))

  def act(params, carry: History, state, tokens, padding, rng):
    trainable, frozen = params
    images = jnp.stack([state.obs["rgb"][c] for c in cameras], axis=1)          # [N, K, H, W, 3]
    features = model.features(BCModel.encoder_params(trainable, frozen), images[:, None], tokens, padding)[:, 0]
    window = History(features=_push(carry.features, features), proprio=_push(carry.proprio, state.obs["proprio"]),
                     prev_actions=_push(carry.prev_actions, carry.last_action),
                     step_mask=_push(carry.step_mask, jnp.ones(features.shape[0])), last_action=carry.last_action)
    actions = model.actions(trainable["policy"], window.features, window.proprio, window.prev_actions,
                            window.step_mask)[:, -1]
    return actions, window.replace(last_action=actions)

  return Agent(init=init, act=act, needs_images=True)


def _instructions(env: env_lib.TaskEnv) -> list[str]:
  return [env.instruction(v, p) for v in range(env.variation_count) for p in range(env.paraphrase_counts[v])]


def instruction_table(env: env_lib.TaskEnv, tokenizer: Tokenizer) -> tuple[np.ndarray, np.ndarray]:
  """Every (variation, paraphrase) instruction tokenized once: tokens int32 [V, P, L], padding [V, P, L]
  (P = most paraphrases of any variation; missing slots are all padding and never indexed)."""
  counts = env.paraphrase_counts
  ids, padding = tokenizer(_instructions(env))
  tokens = np.zeros((env.variation_count, int(counts.max()), tokenizer.length), np.int32)
  mask = np.ones(tokens.shape, np.float32)
  offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
  for v in range(env.variation_count):
    tokens[v, :counts[v]] = ids[offsets[v]:offsets[v] + counts[v]]
    mask[v, :counts[v]] = padding[offsets[v]:offsets[v] + counts[v]]
  return tokens, mask


@dataclasses.dataclass(frozen=True)
class EvalConfig:
  episodes: int = 500
  batch: int = 250          # episodes per compiled chunk (a multiple of the device count)
  seed: int = 0
  gif_episodes: int = 0     # record frames of this many episodes of the first chunk

  def __post_init__(self):
    if self.episodes < 1 or self.batch < 1:
      raise ValueError(f"episodes and batch must be >= 1, got {self.episodes} and {self.batch}")


def make_rollout(env: env_lib.TaskEnv, agent: Agent, num_envs: int, tokens: np.ndarray, padding: np.ndarray,
                 mesh: Mesh, record: int = 0):
  """jit(params, rng, variations [N]) -> (results {success, length, variation, paraphrase, invalid} [N],
  frames uint8 [T+1, record, K, H, W, 3] or None). Shards the episodes over the mesh; results replicated."""
  parallel.check_divisible(num_envs, mesh, "eval batch")
  batch_env = env_lib.BatchedEnv(env, num_envs)
  table_tokens, table_padding = jnp.asarray(tokens), jnp.asarray(padding)
  cameras = env.config.cameras

  def frame(state):
    return jnp.stack([state.obs["rgb"][c][:record] for c in cameras], axis=1)

  def rollout(params, rng, variations):
    rng_reset, rng_act = jax.random.split(rng)
    state = batch_env.reset(rng_reset, variations)
    v, p = state.info["episode"].variation, state.info["paraphrase"]
    tok, pad = table_tokens[v, p], table_padding[v, p]

    def body(carry, t):
      state, agent_carry = carry
      actions, agent_carry = agent.act(params, agent_carry, state, tok, pad, jax.random.fold_in(rng_act, t))
      frames = frame(state) if record else None
      return (batch_env.step(state, actions), agent_carry), frames

    (final, _), frames = jax.lax.scan(body, (state, agent.init(num_envs)), jnp.arange(env.max_steps))
    results = {"success": final.info["success"], "length": final.info["step"], "variation": v, "paraphrase": p,
               "invalid": final.info["invalid_action"]}
    if record:
      frames = jnp.concatenate([frames, frame(final)[None]], axis=0)
    return results, frames

  sharded, replicated = parallel.batch_sharding(mesh), parallel.replicated(mesh)
  # Results come back replicated (a few numbers per episode), so every host of a multi-host mesh
  # can read all of them.
  return jax.jit(rollout, in_shardings=(replicated, replicated, sharded),
                 out_shardings=(replicated, replicated if record else None))


def task_seed(seed: int, task: str) -> jax.Array:
  """The task's base key: the same seed gives each task its own, reproducible episodes."""
  return jax.random.fold_in(jax.random.key(seed), zlib.crc32(task.encode()) & 0x7FFFFFFF)


class TaskEvaluator:
  """One task x agent, compiled once for a chunk size; run(params) evaluates any params of that agent.

  run returns numpy arrays per episode (success, length, variation, paraphrase, invalid), frames
  (uint8 [T+1, G, K, H, W, 3] of the first chunk's first G episodes, or None) and run_s;
  compile_s is the one-time compile cost."""

  def __init__(self, env: env_lib.TaskEnv, agent: Agent, example_params, config: EvalConfig, tokenizer: Tokenizer,
               mesh: Mesh | None = None):
    self.env, self.config = env, config
    self.mesh = mesh or parallel.make_mesh()
    devices = self.mesh.devices.size
    self.batch = min(config.batch, -(-config.episodes // devices) * devices)
    if agent.reads_instructions:
      tokenizer.require_fit(_instructions(env), f"{env.task.name}'s instructions",
                            "the policy's encoder.text_length (retrain it so)")
    tokens, padding = instruction_table(env, tokenizer)
    self.record = min(config.gif_episodes, self.batch)
    rollout = make_rollout(env, agent, self.batch, tokens, padding, self.mesh, self.record)
    t0 = time.perf_counter()
    self._compiled = rollout.lower(example_params, self._key(0), self._variations(0)).compile()
    self.compile_s = time.perf_counter() - t0

  def _key(self, chunk: int) -> jax.Array:
    return jax.random.fold_in(task_seed(self.config.seed, self.env.name), chunk)

  def _variations(self, chunk: int) -> jax.Array:
    ids = np.arange(chunk * self.batch, (chunk + 1) * self.batch)
    variations = (ids % self.env.variation_count).astype(np.int32)
    # Built from the host copy every process has, so a multi-host mesh gets one global array.
    return jax.make_array_from_callback(variations.shape, parallel.batch_sharding(self.mesh), lambda i: variations[i])

  def run_chunk(self, params, chunk: int) -> tuple[dict, np.ndarray | None]:
    """One chunk of `batch` episodes (episode ids chunk*batch ...): host results and frames (or None)."""
    results, frames = self._compiled(params, self._key(chunk), self._variations(chunk))
    return jax.device_get(results), None if frames is None else np.asarray(frames)

  def run(self, params) -> dict:
    episodes = self.config.episodes
    parts, frames = [], None
    t0 = time.perf_counter()
    for c in range(-(-episodes // self.batch)):
      results, chunk_frames = self.run_chunk(params, c)
      parts.append(results)
      if c == 0:
        frames = chunk_frames
    run_s = time.perf_counter() - t0
    out = {k: np.concatenate([p[k] for p in parts])[:episodes] for k in parts[0]}
    return dict(out, frames=frames, run_s=run_s, compile_s=self.compile_s)
