"""The task interface. A task is one file: a subclass of `Task` registered with `@register`.

A task supplies
  * `objects()`: MJCF bodies added to the base scene (and which parts are graspable),
  * `variation_count` and `instructions(variation)`: several paraphrases per variation,
  * `sample(rng, variation, init)`: a random episode layout (free-object poses in qpos, fixture
    poses in body_pos/body_quat, per-env colours) and the task's own state pytree,
  * `evaluate(d, episode)`: pure-JAX success test (may update latched task state and colours),
  * `expert(episode)`: the scripted macro-step actions, `(max_steps, 8)`,
  * `max_steps`: the episode length limit in macro steps.
`setup(scene)` runs once after the scene is compiled, to resolve names into indices.

Static fixtures (button bases, a chest of drawers, target markers) are joint-free bodies whose
model pose is overridden per episode. (MJX-JAX places mocap bodies after the kinematic tree pass,
so children of a mocap body, such as a drawer on its slide, would not follow it.)
"""

import abc
from collections.abc import Callable
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.controller import ACTION_SIZE
from mjx_instruct.sim.scene import Scene, SceneObjects

TOP_DOWN = np.array([0.0, 1.0, 0.0, 0.0], np.float32)  # TCP quaternion with the fingers pointing down


@struct.dataclass
class Episode:
  """Everything that differs between episodes of one task. All leaves are arrays."""
  qpos: jax.Array        # (nq,)
  body_pos: jax.Array    # (nbody, 3) model body offsets: fixtures are placed per episode through these
  body_quat: jax.Array   # (nbody, 4)
  geom_rgba: jax.Array   # (ngeom, 4) per-env colours, used by the renderer
  variation: jax.Array   # () int32
  task: Any              # the task's own pytree (targets, latches, ...)


# "default_first": the default style's first paraphrase alone, one fixed sentence per variation (e5's control:
# does a tuned style help through its detail, or because its wordings barely vary?).
INSTRUCTION_STYLES = ("default", "default_first", "tuned_short", "tuned_long")


def gripper_wordings(text: Callable[[str], str], style: str) -> tuple[str, str]:
  """A tuned template `text(gripper)` in its two paraphrases: the paper's long templates call the gripper
  "the white gripper", its short ones "the gripper"; the second wording says "the robot's gripper"."""
  return text("the white gripper" if style == "tuned_long" else "the gripper"), text("the robot's gripper")


class Task(abc.ABC):
  name: ClassVar[str]
  variation_count: ClassVar[int]
  max_steps: ClassVar[int]

  scene: Scene

  @abc.abstractmethod
  def objects(self) -> SceneObjects:
    ...

  @abc.abstractmethod
  def instructions(self, variation: int) -> tuple[str, ...]:
    """Paraphrases of the instruction for `variation` (a Python int)."""

  def tuned_instructions(self, variation: int, style: str) -> tuple[str, ...]:
    """Step-by-step "tuned_short" / "tuned_long" instructions like the paper's (its Table 4), where a task has them
    (registry.tasks_with_tuned_instructions())."""
    from mjx_instruct.tasks import registry  # registry imports this module
    raise ValueError(f"task {self.name!r} has no {style!r} instructions; use instructions='default' "
                     f"(tuned ones exist for {', '.join(registry.tasks_with_tuned_instructions())})")

  def instructions_in_style(self, variation: int, style: str) -> tuple[str, ...]:
    if style not in INSTRUCTION_STYLES:
      raise ValueError(f"unknown instruction style {style!r}; choose from {', '.join(INSTRUCTION_STYLES)}")
    if style == "default":
      return self.instructions(variation)
    if style == "default_first":
      return self.instructions(variation)[:1]
    return self.tuned_instructions(variation, style)

  def setup(self, scene: Scene) -> None:
    self.scene = scene

  @abc.abstractmethod
  def sample(self, rng: jax.Array, variation: jax.Array, init: Episode) -> Episode:
    """A random layout for `variation` (traced int32), starting from the scene defaults `init`."""

  @abc.abstractmethod
  def evaluate(self, d, episode: Episode) -> tuple[jax.Array, Episode]:
    """(success: bool array, episode with updated latches/colours) after a macro step."""

  @abc.abstractmethod
  def expert(self, episode: Episode) -> jax.Array:
    """(max_steps, 8) scripted actions; rows past the plan repeat its last action."""

  # Shared helpers for concrete tasks.

  def check_variation(self, variation: int) -> int:
    if not 0 <= int(variation) < self.variation_count:
      raise ValueError(f"task {self.name!r} has variations 0..{self.variation_count - 1}, got {variation}")
    return int(variation)

  def tcp_position(self, d) -> jax.Array:
    return d.site_xpos[self.scene.ids.tcp_site]

  def attached_body(self, d) -> jax.Array:
    """Body id welded to the hand, or -1."""
    ids = self.scene.ids
    if not len(ids.grasp_bodies):
      return jnp.int32(-1)
    active = d.eq_active[ids.grasp_welds]
    return jnp.where(jnp.any(active), jnp.asarray(ids.grasp_bodies)[jnp.argmax(active)], -1)


def action(pos, open_fraction, yaw=0.0, quat=None) -> jax.Array:
  """An (8,) action at `pos`; top-down grasp rotated by `yaw` about world z unless `quat` is given."""
  if quat is None:
    quat = transforms.quat_mul(transforms.yaw_quat(yaw), jnp.asarray(TOP_DOWN))
  return jnp.concatenate([jnp.asarray(pos, jnp.float32), quat, jnp.reshape(jnp.float32(open_fraction), (1,))])


def pad_plan(actions, max_steps: int) -> jax.Array:
  """Stacks a list of (8,) actions and pads to (max_steps, 8) by repeating the last one."""
  plan = jnp.stack(actions)
  if plan.shape[0] > max_steps:
    raise ValueError(f"expert plan has {plan.shape[0]} steps, more than max_steps={max_steps}")
  return jnp.concatenate([plan, jnp.broadcast_to(plan[-1], (max_steps - plan.shape[0], ACTION_SIZE))], axis=0)


def set_free_pose(qpos, qpos_adr: int, pos, quat=None):
  """Writes a free joint's position (and quaternion) into qpos."""
  qpos = qpos.at[qpos_adr:qpos_adr + 3].set(pos)
  if quat is not None:
    qpos = qpos.at[qpos_adr + 3:qpos_adr + 7].set(quat)
  return qpos


def place_body(episode: "Episode", body_id: int, pos, quat=None) -> "Episode":
  """Moves a static fixture body (and everything attached to it) for this episode."""
  episode = episode.replace(body_pos=episode.body_pos.at[body_id].set(pos))
  if quat is not None:
    episode = episode.replace(body_quat=episode.body_quat.at[body_id].set(quat))
  return episode


def grasp_yaw(yaw) -> jax.Array:
  """Folds an object's yaw into [-pi/4, pi/4] (square objects are 4-fold symmetric) for a reachable grasp."""
  return jnp.mod(yaw + jnp.pi / 4, jnp.pi / 2) - jnp.pi / 4
