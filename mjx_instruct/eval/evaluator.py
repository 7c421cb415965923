"""Closed-loop evaluation: batches of whole episodes, sharded over devices, in programs compiled once.

Compiling costs far more than running (about a minute per task on a GPU with the B/16 encoder in the
loop, seconds to run 500 episodes), so the loop is cut where the programs stop depending on the task:
- per task and chunk size C, `reset` (C envs, episode e gets variation e mod V so variations are
  balanced; each episode's instruction tokens looked up in a table built once outside jit) and `step`
  (one macro step of all C envs: IK, physics, success check, cameras rendered);
- per agent and chunk size, its `act` (render -> encode -> policy over its history window), which sees
  only observations, whose shapes are the same for every task: it compiles once for a whole suite.
The host loops over the task's max_steps macro steps, dispatching `act` and `step` asynchronously;
finished episodes stay frozen. The chunk's leading axis is sharded over the mesh's "data" axis, so D
devices each run C/D episodes.

Agents share one interface (init(num_envs) -> carry; act(params, carry, obs, tokens, padding, rng)
-> (actions [N, 8], carry)). The task's scripted expert (sanity: ~100%), the random policy (floor) and
noisy experts in between are not agents: `step` itself replaces the agent's actions by the expert's,
each with probability `expert_noise` a random action, so they run in any compiled env, the policy's
rendered ones too, without calling the policy.

The learned policy's history window is built exactly like training windows (train/data_source.py):
rolling buffers of the last h steps' features, proprio and previous actions, right-aligned (slot h-1
= now), step_mask 0 for slots before the episode began, previous action zeros at the first step.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import threading
import time
import zlib
from collections.abc import Callable, Sequence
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
from mjx_instruct.tasks.base import ACTION_SIZE, TOP_DOWN
from mjx_instruct.train import parallel
from mjx_instruct.train.model import BCModel

# Random-policy targets: the arm's top-down workspace in front of the base (tasks spawn inside it).
RANDOM_LOW = (0.0, -0.3, TABLE_Z + 0.02)
RANDOM_HIGH = (0.4, 0.3, TABLE_Z + 0.45)


class Agent(NamedTuple):
  """init(num_envs) -> carry; act(params, carry, obs, tokens [N,L], padding [N,L], rng) -> (actions [N,8], carry).
  obs: a batch of State.obs (rgb per camera, proprio, gripper_pose). needs_images: whether observations
  must be rendered; reads_instructions: whether act uses the tokens."""

  init: Callable[[int], Any]
  act: Callable[..., tuple[jax.Array, Any]]
  needs_images: bool
  reads_instructions: bool = True


# expert_noise of the scripted reference agents: the expert itself, and the random policy.
EXPERT_NOISE, RANDOM_NOISE = 0.0, 1.0


def scripted_actions(state: env_lib.State, noise: jax.Array, rng: jax.Array) -> jax.Array:
  """The task's expert actions [N, 8] for this macro step, each replaced with probability `noise` by a
  random one: a uniform target in the workspace, top-down with a random yaw, gripper open or closed
  at random."""
  plan = state.info["expert_actions"]                       # [N, max_steps, 8]
  n = plan.shape[0]
  t = jnp.clip(state.info["step"], 0, plan.shape[1] - 1)
  expert = jnp.take_along_axis(plan, t[:, None, None], axis=1)[:, 0]
  rng_pos, rng_yaw, rng_grip, rng_pick = jax.random.split(rng, 4)
  pos = jax.random.uniform(rng_pos, (n, 3), minval=jnp.asarray(RANDOM_LOW), maxval=jnp.asarray(RANDOM_HIGH))
  yaw = jax.random.uniform(rng_yaw, (n,), minval=-jnp.pi, maxval=jnp.pi)
  quat = jax.vmap(lambda y: transforms.quat_mul(transforms.yaw_quat(y), jnp.asarray(TOP_DOWN)))(yaw)
  grip = jax.random.bernoulli(rng_grip, 0.5, (n, 1)).astype(jnp.float32)
  random = jnp.concatenate([pos, quat, grip], axis=1)
  return jnp.where(jax.random.uniform(rng_pick, (n, 1)) < noise, random, expert)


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

  def act(params, carry: History, obs, tokens, padding, rng):
    trainable, frozen = params
    images = jnp.stack([obs["rgb"][c] for c in cameras], axis=1)                # [N, K, H, W, 3]
    features = model.features(BCModel.encoder_params(trainable, frozen), images[:, None], tokens, padding)[:, 0]
    window = History(features=_push(carry.features, features), proprio=_push(carry.proprio, obs["proprio"]),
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




def _streams(key: jax.Array, t: jax.Array) -> tuple[jax.Array, jax.Array]:
  """A chunk's random streams: the envs' reset, and step t's (the agent's act and the expert's noise)."""
  rng_reset, rng_steps = jax.random.split(key)
  return rng_reset, jax.random.fold_in(rng_steps, t)


def _env_programs(env: env_lib.TaskEnv, num_envs: int, mesh: Mesh, record: int):
  """(reset, step), jitted:
  reset(key, variations [N], table_tokens [V,P,L], table_padding [V,P,L]) -> (state, tokens [N,L],
  padding [N,L], frames), each episode's instruction looked up in the tables (instruction_table);
  step(state, actions [N,8], expert_noise, key, t) -> (state, results, frames), expert_noise < 0 taking
  `actions`, else the noisy expert's. results {success, length, variation, paraphrase, invalid} [N] and
  frames uint8 [record, K, H, W, 3] (None when record is 0) come back replicated, so every host of a
  multi-host mesh can read them; the rest stays sharded over the mesh. Neither program depends on the
  agent or its tokenizer, so a persistent compilation cache serves them to every model evaluated on
  the task at this chunk size and image size."""
  batch_env = env_lib.BatchedEnv(env, num_envs)
  cameras = env.config.cameras

  def frames(state):
    return jnp.stack([state.obs["rgb"][c][:record] for c in cameras], axis=1) if record else None

  def reset(key, variations, table_tokens, table_padding):
    state = batch_env.reset(_streams(key, 0)[0], variations)
    v, p = state.info["episode"].variation, state.info["paraphrase"]
    return state, table_tokens[v, p], table_padding[v, p], frames(state)

  def step(state, actions, expert_noise, key, t):
    expert = scripted_actions(state, jnp.maximum(expert_noise, 0.0), _streams(key, t)[1])
    state = batch_env.step(state, jnp.where(expert_noise < 0, actions, expert))
    info = state.info
    results = {"success": info["success"], "length": info["step"], "variation": info["episode"].variation,
               "paraphrase": info["paraphrase"], "invalid": info["invalid_action"]}
    return state, results, frames(state)

  sharded, replicated = parallel.batch_sharding(mesh), parallel.replicated(mesh)
  frame_sharding = replicated if record else None
  return (jax.jit(reset, in_shardings=(replicated, sharded, replicated, replicated),
                  out_shardings=(sharded, sharded, sharded, frame_sharding)),
          jax.jit(step, in_shardings=(sharded, sharded, replicated, replicated, replicated),
                  out_shardings=(sharded, replicated, frame_sharding), donate_argnums=0))


class AgentPrograms(NamedTuple):
  """An agent's compiled programs for one chunk size: init() -> carry and
  act(params, carry, obs, tokens, padding, key, t) -> (actions, carry), batch-sharded."""
  init: Any
  act: Any
  compile_s: float


def _compile_agent(agent: Agent, params, num_envs: int, obs, tokens, padding, mesh: Mesh) -> AgentPrograms:
  sharded, replicated = parallel.batch_sharding(mesh), parallel.replicated(mesh)
  start = time.perf_counter()
  init = jax.jit(lambda: agent.init(num_envs), out_shardings=sharded)
  carry = jax.eval_shape(init)

  def act(params, carry, obs, tokens, padding, key, t):
    return agent.act(params, carry, obs, tokens, padding, _streams(key, t)[1])

  act = jax.jit(act, in_shardings=(replicated, sharded, sharded, sharded, sharded, replicated, replicated),
                out_shardings=(sharded, sharded), donate_argnums=1)
  key = jax.eval_shape(lambda: jax.random.key(0))
  compiled_act = act.lower(params, carry, obs, tokens, padding, key, jax.ShapeDtypeStruct((), jnp.int32)).compile()
  return AgentPrograms(init.lower().compile(), compiled_act, time.perf_counter() - start)


class ActCompiler:
  """Agents' compiled programs, shared by the evaluators of every task. An agent's act sees only
  observations, whose shapes do not depend on the task, so one compile per chunk size serves a whole
  suite: the first evaluator to ask compiles (others asking meanwhile wait for it)."""

  def __init__(self):
    self._lock = threading.Lock()
    self._programs: dict[tuple, tuple[Agent, concurrent.futures.Future]] = {}

  def get(self, agent: Agent, params, num_envs: int, obs, tokens, padding, mesh: Mesh) -> tuple[AgentPrograms, bool]:
    """(the programs, whether this call compiled them). obs, tokens, padding: abstract or concrete batches."""
    shapes = jax.tree.map(lambda x: (tuple(x.shape), str(x.dtype)), (obs, tokens, padding))
    key = (id(agent), num_envs, str(shapes), tuple(mesh.device_ids.flat))
    with self._lock:
      entry = self._programs.get(key)
      compiles_here = entry is None
      if compiles_here:  # the agent is kept with its programs, so its id is not reused while cached
        entry = self._programs[key] = (agent, concurrent.futures.Future())
    future = entry[1]
    if compiles_here:
      try:
        future.set_result(_compile_agent(agent, params, num_envs, obs, tokens, padding, mesh))
      except BaseException as e:
        future.set_exception(e)
        raise
    return future.result(), compiles_here


def task_seed(seed: int, task: str) -> jax.Array:
  """The task's base key: the same seed gives each task its own, reproducible episodes."""
  return jax.random.fold_in(jax.random.key(seed), zlib.crc32(task.encode()) & 0x7FFFFFFF)


class TaskEvaluator:
  """One task's env programs compiled for a chunk size, and the agents' acts (through `act_compiler`,
  which shares them with other tasks' evaluators).

  run(agent, params) evaluates any params of one of `agents`; run_expert(noise) the scripted expert,
  each action replaced with probability `noise` by a random one (EXPERT_NOISE, RANDOM_NOISE). Both
  return numpy arrays per episode (success, length, variation, paraphrase, invalid), frames (uint8
  [T+1, G, K, H, W, 3] of the first chunk's first G episodes, or None), run_s, compile_s (this task's
  env programs) and act_compile_s (the agent's act if this evaluator compiled it, else 0)."""

  def __init__(self, env: env_lib.TaskEnv, config: EvalConfig, tokenizer: Tokenizer, mesh: Mesh | None = None,
               agents: Sequence[tuple[Agent, Any]] = (), act_compiler: ActCompiler | None = None):
    self.env, self.config = env, config
    self.mesh = mesh or parallel.make_mesh()
    devices = self.mesh.devices.size
    self.batch = min(config.batch, -(-config.episodes // devices) * devices)
    parallel.check_divisible(self.batch, self.mesh, "eval batch")
    for agent, _ in agents:
      if agent.needs_images and not env.config.render:
        raise ValueError(f"an agent that needs images was given {env.name!r}'s env without rendering; "
                         "make it with render=True")
      if agent.reads_instructions:
        tokenizer.require_fit(_instructions(env), f"{env.task.name}'s instructions",
                              "the policy's encoder.text_length (retrain it so)")
    self._tables = tuple(self._host_array(table, parallel.replicated(self.mesh))
                         for table in instruction_table(env, tokenizer))
    self.record = min(config.gif_episodes, self.batch)
    reset, step = _env_programs(env, self.batch, self.mesh, self.record)
    key, variations = self._key(0), self._variations(0)
    self._no_actions = self._host_array(np.zeros((self.batch, ACTION_SIZE), np.float32),
                                        parallel.batch_sharding(self.mesh))
    start = time.perf_counter()
    state, tokens, padding, _ = jax.eval_shape(reset, key, variations, *self._tables)
    lowered = (reset.lower(key, variations, *self._tables),
               step.lower(state, self._no_actions, jnp.float32(0), key, np.int32(0)))
    # XLA compiles a program mostly on one thread, so the two compile side by side.
    with concurrent.futures.ThreadPoolExecutor(2, thread_name_prefix="env-compile") as pool:
      self._reset, self._step = pool.map(lambda program: program.compile(), lowered)
    self.compile_s = time.perf_counter() - start
    act_compiler = act_compiler or ActCompiler()
    self._agents, self._act_compile_s = {}, {}
    for agent, params in agents:
      programs, compiled_here = act_compiler.get(agent, params, self.batch, state.obs, tokens, padding, self.mesh)
      self._agents[id(agent)] = programs
      self._act_compile_s[id(agent)] = programs.compile_s if compiled_here else 0.0

  def _key(self, chunk: int) -> jax.Array:
    return jax.random.fold_in(task_seed(self.config.seed, self.env.name), chunk)

  @staticmethod
  def _host_array(host: np.ndarray, sharding) -> jax.Array:
    # Built from the host copy every process has, so a multi-host mesh gets one global array.
    return jax.make_array_from_callback(host.shape, sharding, lambda i: host[i])

  def _variations(self, chunk: int) -> jax.Array:
    ids = np.arange(chunk * self.batch, (chunk + 1) * self.batch)
    return self._host_array((ids % self.env.variation_count).astype(np.int32), parallel.batch_sharding(self.mesh))

  def act_compile_s(self, agent: Agent) -> float:
    """Seconds this evaluator spent compiling the agent's act (0 where another task's evaluator did)."""
    self._programs(agent)
    return self._act_compile_s[id(agent)]

  def _programs(self, agent: Agent) -> AgentPrograms:
    if id(agent) not in self._agents:
      raise ValueError("this agent was not among the TaskEvaluator's `agents`, so its act was not compiled; pass it there")
    return self._agents[id(agent)]

  def initial_states(self, chunk: int) -> env_lib.State:
    """The batch of states that chunk `chunk`'s episodes start from (sharded over the mesh)."""
    return self._start(chunk)[0]

  def _start(self, chunk: int):
    """The chunk's reset: (states, tokens, padding, frames)."""
    return self._reset(self._key(chunk), self._variations(chunk), *self._tables)

  def run_chunk(self, chunk: int, agent: Agent | None = None, params=None,
                expert_noise: float | None = None) -> tuple[dict, np.ndarray | None]:
    """One chunk of `batch` episodes (episode ids chunk*batch ...) of the agent, or of the scripted
    expert if expert_noise is given: host results and frames (or None)."""
    programs = None if expert_noise is not None else self._programs(agent)
    key = self._key(chunk)
    noise = jnp.float32(-1.0 if expert_noise is None else expert_noise)
    state, tokens, padding, frame = self._start(chunk)
    frames, carry = [frame], programs.init() if programs else None
    for t in range(self.env.max_steps):  # dispatched asynchronously; the host waits only for the results
      t = np.int32(t)
      actions = self._no_actions
      if programs:
        actions, carry = programs.act(params, carry, state.obs, tokens, padding, key, t)
      state, results, frame = self._step(state, actions, noise, key, t)
      frames.append(frame)
    return jax.device_get(results), np.stack([np.asarray(f) for f in frames]) if self.record else None

  def run(self, agent: Agent, params) -> dict:
    return self._run(agent, params, None, self.act_compile_s(agent))

  def run_expert(self, noise: float = EXPERT_NOISE) -> dict:
    if not 0.0 <= noise <= 1.0:
      raise ValueError(f"the expert's noise is a probability in [0, 1], got {noise}")
    return self._run(None, None, noise, 0.0)

  def _run(self, agent, params, expert_noise, act_compile_s: float) -> dict:
    episodes = self.config.episodes
    parts, frames = [], None
    start = time.perf_counter()
    for c in range(-(-episodes // self.batch)):
      results, chunk_frames = self.run_chunk(c, agent, params, expert_noise)
      parts.append(results)
      if c == 0:
        frames = chunk_frames
    run_s = time.perf_counter() - start
    out = {k: np.concatenate([p[k] for p in parts])[:episodes] for k in parts[0]}
    return dict(out, frames=frames, run_s=run_s, compile_s=self.compile_s, act_compile_s=act_compile_s)
