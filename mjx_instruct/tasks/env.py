"""RLBench-style environments in MuJoCo Playground / Brax conventions.

    env = make("push_buttons", image_size=128)
    state = env.reset(rng)                 # or env.reset(rng, variation)
    state = env.step(state, action)        # one macro step; action (8,) = xyz, quat (w,x,y,z), gripper open

`reset` and `step` are pure, jit- and vmap-able. `BatchedEnv` runs N episodes in parallel,
balanced over the task's variations (`auto_reset=True` restarts each finished episode in the same
step, as Brax's training wrappers do). Playground's model properties are there too: `mj_model`,
`mjx_model`, `dt` (one macro step), `sim_dt`, `n_substeps`, `observation_size`. Observations: RGB per camera (uint8 H x W x 3), optional
depth, proprio (4,) = [gripper open, left finger, right finger, time] as in InstructRL, and the
gripper pose (7,). Reward is sparse success; `done` on success, time limit or a failed
(non-finite) action. Once done, `step` leaves the state unchanged, so episodes can run in a
fixed-length `lax.scan`.
"""

import dataclasses
import functools
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from mujoco import mjx

from mjx_instruct.sim import controller as controller_lib
from mjx_instruct.sim.render import Renderer
from mjx_instruct.sim.scene import DEFAULT_CAMERAS, Scene, build_scene
from mjx_instruct.tasks import registry
from mjx_instruct.tasks.base import ACTION_SIZE, Episode, Task


@struct.dataclass
class State:
  data: mjx.Data
  obs: dict
  reward: jax.Array
  done: jax.Array
  metrics: dict
  info: dict


@dataclasses.dataclass(frozen=True)
class EnvConfig:
  image_size: int = 128
  cameras: tuple[str, ...] = DEFAULT_CAMERAS
  render: bool = True            # False: observations carry no images (fast expert rollouts)
  depth: bool = False
  renderer_backend: str = "jax"  # or "warp" where warp-lang is installed
  shadows: bool = True
  instructions: str = "default"  # one of tasks.base.INSTRUCTION_STYLES
  controller: controller_lib.ControllerConfig = controller_lib.ControllerConfig()


class TaskEnv:
  """One task, one episode. Use jax.vmap or BatchedEnv for many."""

  def __init__(self, task: Task | str, config: EnvConfig = EnvConfig()):
    self.task = registry.make_task(task) if isinstance(task, str) else task
    self.config = config
    self.scene: Scene = build_scene(self.task.objects())
    self.task.setup(self.scene)
    self.controller = controller_lib.ArmController.create(self.scene, config.controller)
    self.renderer = (Renderer.create(self.scene.mj_model, config.cameras, config.image_size, config.image_size,
                                     backend=config.renderer_backend, shadows=config.shadows)
                     if config.render else None)
    counts = [len(self.instructions(v)) for v in range(self.task.variation_count)]
    self.paraphrase_counts = np.asarray(counts, np.int32)

  @property
  def name(self) -> str:
    return self.task.name

  @property
  def variation_count(self) -> int:
    return self.task.variation_count

  @property
  def max_steps(self) -> int:
    return self.task.max_steps

  @property
  def action_size(self) -> int:
    return ACTION_SIZE

  @property
  def mj_model(self):
    """The MuJoCo model of the task's scene (fixtures at their default placements)."""
    return self.scene.mj_model

  @property
  def mjx_model(self) -> mjx.Model:
    return self.scene.mjx_model

  @property
  def sim_dt(self) -> float:
    return float(self.scene.mj_model.opt.timestep)

  @property
  def n_substeps(self) -> int:
    """Physics substeps in one macro step."""
    return self.config.controller.substeps

  @property
  def dt(self) -> float:
    """Simulated seconds of one macro step (one `step`)."""
    return self.n_substeps * self.sim_dt

  @functools.cached_property
  def observation_size(self) -> dict:
    """The shape of every observation, as a pytree like `obs` (Playground's convention for dict observations)."""
    abstract = jax.eval_shape(self.reset, jax.random.PRNGKey(0))
    return jax.tree_util.tree_map(lambda x: x.shape, abstract.obs)

  @property
  def unwrapped(self) -> "TaskEnv":
    return self

  def instructions(self, variation: int) -> tuple[str, ...]:
    """The paraphrases of `variation` in this env's instruction style."""
    return self.task.instructions_in_style(self.task.check_variation(variation), self.config.instructions)

  def instruction(self, variation: int, paraphrase: int) -> str:
    return self.instructions(variation)[int(paraphrase)]

  # -- Brax / Playground interface -------------------------------------------------------

  def reset(self, rng: jax.Array, variation: jax.Array | int | None = None) -> State:
    """A new episode. `variation` defaults to a uniformly random one."""
    rng_var, rng_text, rng_layout = jax.random.split(rng, 3)
    if variation is None:
      variation = jax.random.randint(rng_var, (), 0, self.variation_count)
    elif isinstance(variation, (int, np.integer)):
      variation = self.task.check_variation(variation)
    variation = jnp.clip(jnp.asarray(variation, jnp.int32), 0, self.variation_count - 1)
    paraphrase = jax.random.randint(rng_text, (), 0, jnp.asarray(self.paraphrase_counts)[variation])

    m = self.scene.mj_model
    init = Episode(qpos=jnp.asarray(self.scene.home_qpos, jnp.float32),
                   body_pos=jnp.asarray(m.body_pos, jnp.float32), body_quat=jnp.asarray(m.body_quat, jnp.float32),
                   geom_rgba=jnp.asarray(m.geom_rgba, jnp.float32), variation=variation, task=None)
    episode = self.task.sample(rng_layout, variation, init)
    mx = self._episode_model(episode)
    ids = self.scene.ids
    d = mjx.make_data(mx, device=jax.local_devices()[0])  # an eager reset too; see scene.build_scene
    ctrl = d.ctrl.at[ids.arm_ctrl].set(episode.qpos[ids.arm_qpos]).at[ids.finger_ctrl].set(
        episode.qpos[ids.finger_qpos])
    d = d.replace(qpos=episode.qpos, ctrl=ctrl)
    # Positions only: everything a task or camera reads at reset. `mjx.step` recomputes the whole
    # forward pass from qpos/qvel/ctrl anyway (the solver's warm start is zero either way), so the
    # physics is the same as after `mjx.forward`, whose contacts and solver would double the XLA
    # compile time of a jitted reset.
    d = mjx.camlight(mx, mjx.kinematics(mx, d))
    gripper = self.controller.initial_gripper()
    success, episode = self.task.evaluate(d, episode)
    info = {
        "episode": episode,
        "gripper": gripper,
        "paraphrase": paraphrase.astype(jnp.int32),
        "step": jnp.int32(0),
        "success": success,
        "invalid_action": jnp.bool_(False),
        "unreachable_steps": jnp.int32(0),
        "ik_position_error": jnp.float32(0.0),
        "ik_rotation_error": jnp.float32(0.0),
        "expert_actions": self.task.expert(episode),
    }
    zero = jnp.float32(0.0)
    return State(data=d, obs=self._observe(d, gripper, info), reward=zero, done=jnp.bool_(False),
                 metrics={"success": success.astype(jnp.float32), "steps": zero}, info=info)

  def step(self, state: State, action: jax.Array) -> State:
    """One macro step. Invalid (non-finite) actions end the episode as a failure, with no motion."""
    return self._step(state, action, record=False)[0]

  def step_recorded(self, state: State, action: jax.Array) -> tuple[State, controller_lib.SubstepTrace]:
    """`step` plus the arm after every physics substep (leaves (substeps, ...)), for dense trajectories.

    The trace of a step taken from a done state is meaningless (that state stays frozen).
    """
    return self._step(state, action, record=True)

  def _step(self, state: State, action: jax.Array, record: bool):
    action = jnp.asarray(action, jnp.float32)
    if action.shape != (ACTION_SIZE,):
      raise ValueError(f"action must have shape ({ACTION_SIZE},) = xyz, quaternion (w, x, y, z), gripper "
                       f"open; got {action.shape}. For batches use BatchedEnv or jax.vmap.")
    valid = jnp.all(jnp.isfinite(action)) & (jnp.linalg.norm(action[3:7]) > 1e-6)
    pos, quat = self.controller.tcp_pose(state.data)
    hold = jnp.concatenate([pos, quat, state.info["gripper"].command[None]])
    safe_action = jnp.where(valid, action, hold)

    mx = self._episode_model(state.info["episode"])
    if record:
      d, gripper, macro, trace = self.controller.execute_recorded(mx, state.data, state.info["gripper"], safe_action)
    else:
      (d, gripper, macro), trace = self.controller.execute(mx, state.data, state.info["gripper"], safe_action), None
    success, episode = self.task.evaluate(d, state.info["episode"])
    success = success & valid
    step = state.info["step"] + 1
    physics_ok = jnp.all(jnp.isfinite(d.qpos)) & jnp.all(jnp.isfinite(d.qvel))
    done = success | (step >= self.max_steps) | ~valid | ~physics_ok
    info = dict(state.info, episode=episode, gripper=gripper, step=step, success=success,
                invalid_action=state.info["invalid_action"] | ~valid | ~physics_ok,
                unreachable_steps=state.info["unreachable_steps"] + (~macro.reachable & valid).astype(jnp.int32),
                ik_position_error=macro.ik_position_error, ik_rotation_error=macro.ik_rotation_error)
    new = State(data=d, obs=self._observe(d, gripper, info), reward=success.astype(jnp.float32), done=done,
                metrics={"success": success.astype(jnp.float32), "steps": step.astype(jnp.float32)}, info=info)
    # Finished episodes stay frozen, so fixed-length scans over macro steps are safe.
    return jax.tree_util.tree_map(lambda old, upd: jnp.where(state.done, old, upd), state, new), trace

  def _episode_model(self, episode: Episode) -> mjx.Model:
    """The MJX model with this episode's fixture placements (batched under vmap)."""
    return self.scene.mjx_model.replace(body_pos=episode.body_pos, body_quat=episode.body_quat)

  # -- observations ----------------------------------------------------------------------

  def _observe(self, d: mjx.Data, gripper: controller_lib.GripperState, info: dict) -> dict:
    ids = self.scene.ids
    pos, quat = self.controller.tcp_pose(d)
    fingers = d.qpos[ids.finger_qpos]
    time = info["step"].astype(jnp.float32) / self.max_steps
    obs = {
        "proprio": jnp.concatenate([(gripper.command >= 0.5).astype(jnp.float32)[None], fingers, time[None]]),
        "gripper_pose": jnp.concatenate([pos, quat]),
    }
    if self.renderer is not None:
      rgb, depth = self.renderer.render(d, info["episode"].geom_rgba)
      obs["rgb"] = {cam: rgb[i] for i, cam in enumerate(self.config.cameras)}
      if self.config.depth:
        obs["depth"] = {cam: depth[i] for i, cam in enumerate(self.config.cameras)}
    return obs


class BatchedEnv:
  """N parallel episodes of one task, variations balanced (episode i gets variation i mod V).

  With `auto_reset`, `step` starts a new episode in every env whose episode ends in that step, as Brax's
  auto-reset wrapper does: the returned state is the new episode's (its obs, data and info), except
  `done`, `reward` and `metrics`, which are the finished episode's last step. So `reward` 1 with `done`
  means success. The new episode keeps the env's variation and draws a fresh layout and paraphrase
  from a key carried in `info["reset_rng"]`; the next `step` runs it.
  """

  def __init__(self, env: TaskEnv, num_envs: int, auto_reset: bool = False):
    if num_envs < 1:
      raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    self.env, self.num_envs, self.auto_reset = env, num_envs, auto_reset

  def reset(self, rng: jax.Array, variations: jax.Array | Sequence[int] | None = None) -> State:
    if variations is None:
      variations = jnp.arange(self.num_envs) % self.env.variation_count
    variations = jnp.asarray(variations, jnp.int32)
    if variations.shape != (self.num_envs,):
      raise ValueError(f"variations must have shape ({self.num_envs},), got {variations.shape}")
    try:
      concrete = np.asarray(variations)
    except jax.errors.TracerArrayConversionError:  # traced under jit: checked by clipping in reset
      concrete = np.zeros(0, np.int32)
    bad = concrete[(concrete < 0) | (concrete >= self.env.variation_count)]
    if len(bad):
      raise ValueError(f"task {self.env.name!r} has variations 0..{self.env.variation_count - 1}, got {bad.tolist()}")
    if not self.auto_reset:
      return jax.vmap(self.env.reset)(jax.random.split(rng, self.num_envs), variations)
    rng, later = jax.random.split(rng)
    return self._reset_carrying_keys(jax.random.split(rng, self.num_envs), jax.random.split(later, self.num_envs),
                                     variations)

  def _reset_carrying_keys(self, keys: jax.Array, later: jax.Array, variations: jax.Array) -> State:
    state = jax.vmap(self.env.reset)(keys, variations)
    return state.replace(info=dict(state.info, reset_rng=later))

  def step(self, state: State, actions: jax.Array) -> State:
    actions = jnp.asarray(actions)
    if actions.shape != (self.num_envs, ACTION_SIZE):
      raise ValueError(f"actions must have shape ({self.num_envs}, {ACTION_SIZE}), got {actions.shape}")
    if not self.auto_reset:
      return jax.vmap(self.env.step)(state, actions)
    if "reset_rng" not in state.info:
      raise ValueError("this state was not made by an auto_reset BatchedEnv's reset; start from its reset")
    # A state returned done is already the next episode's start (see the class docstring).
    new = jax.vmap(self.env.step)(state.replace(done=jnp.zeros_like(state.done)), actions)

    def restart(new: State) -> State:
      keys = jax.vmap(jax.random.split)(new.info["reset_rng"])
      fresh = self._reset_carrying_keys(keys[:, 0], keys[:, 1], new.info["episode"].variation)
      merged = where_episodes(new.done, fresh, new)
      return merged.replace(done=new.done, reward=new.reward, metrics=new.metrics)

    # Resets (a render of every env) run only in steps where some episode ended.
    return jax.lax.cond(jnp.any(new.done), restart, lambda new: new, new)


def where_episodes(mask: jax.Array, if_true: State, if_false: State) -> State:
  """Per episode of a batch: `if_true`'s state where mask [N] is set, else `if_false`'s."""
  return jax.tree_util.tree_map(
      lambda a, b: jnp.where(mask.reshape(mask.shape + (1,) * (b.ndim - 1)), a, b), if_true, if_false)


def make(task: str, **config: Any) -> TaskEnv:
  """`make("reach_target", image_size=64, render=False)`: a TaskEnv with EnvConfig fields as keywords."""
  fields = {f.name for f in dataclasses.fields(EnvConfig)}
  unknown = set(config) - fields
  if unknown:
    raise TypeError(f"unknown env option(s) {sorted(unknown)}; valid: {sorted(fields)}")
  if "cameras" in config:
    config["cameras"] = tuple(config["cameras"])
  return TaskEnv(task, EnvConfig(**config))


def rollout_expert(env: TaskEnv, state: State) -> State:
  """Runs the task's scripted expert for max_steps macro steps (lax.scan; vmap it for batches)."""
  def body(state, t):
    return env.step(state, state.info["expert_actions"][t]), None
  state, _ = jax.lax.scan(body, state, jnp.arange(env.max_steps))
  return state
