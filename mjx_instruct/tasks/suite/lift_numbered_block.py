"""lift_numbered_block: grasp the block showing the named number and lift it (RLBench `lift_numbered_block`).

Three free 5 cm cubes of one colour marked 1, 2 and 3, resampled at least 20 cm apart with
random yaw (static task: no task-frame placement). Variations: the number (3). Success: that
block is grasped and its centre is in a 5 x 5 x 10 cm region 22.5 cm above where it started (the
height the expert's lift brings it to).

Difference from RLBench: the numbers are textures there; here each cube shows its number as
dark pips on its top face, as on a die (one geom per pip, drawn only), which the shoulder and
wrist cameras see from above. The spawn plane is trimmed to the workspace.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import placement
from mjx_instruct.tasks.base import Task, action, grasp_yaw, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite.pick_and_lift import CUBE_HALF

SPAWN_LOW, SPAWN_HIGH = (0.02, -0.26), (0.36, 0.26)
NUMBERS = (1, 2, 3)
BLOCKS = tuple(f"block{n}" for n in NUMBERS)
LIFT = 0.225                       # block centre rise at the end of the expert's lift
REGION_HALF = (0.025, 0.025, 0.05)
_PIPS = {1: ((0.0, 0.0),), 2: ((-1, -1), (1, 1)), 3: ((-1, -1), (0.0, 0.0), (1, 1))}  # die layouts
_PIP_SPACING = 0.013


def numbered_block_xml(name: str, number: int) -> str:
  pips = "".join(
      f'<geom type="box" size="0.0045 0.0045 0.0006" pos="{_PIP_SPACING * u} {_PIP_SPACING * v} {CUBE_HALF}" '
      f'rgba="0.08 0.08 0.1 1" mass="0" {collision_attrs("visual")}/>'
      for u, v in _PIPS[number])
  return (f'<body name="{name}" pos="0 0 {TABLE_Z + CUBE_HALF}"><freejoint name="{name}"/>'
          f'<geom name="{name}" type="box" size="{CUBE_HALF} {CUBE_HALF} {CUBE_HALF}" mass="0.125" '
          f'rgba="0.93 0.86 0.62 1" friction="1 0.01 0.001" {collision_attrs("object")}/>{pips}'
          f'<site name="{name}_grasp" size="0.005" rgba="0 0 0 0" group="4"/></body>')


@struct.dataclass
class NumberedState:
  blocks: jax.Array  # (3, 3) block centres at reset, in NUMBERS order
  yaws: jax.Array    # (3,)


@register
class LiftNumberedBlock(Task):
  name = "lift_numbered_block"
  variation_count = len(NUMBERS)
  max_steps = 5

  def objects(self):
    return SceneObjects(worldbody="".join(numbered_block_xml(b, n) for b, n in zip(BLOCKS, NUMBERS)),
                        graspables=tuple(Graspable(b, f"{b}_grasp") for b in BLOCKS))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = [scene.joint_qpos(b) for b in BLOCKS]
    self._bodies = jnp.array([scene.body_id(b) for b in BLOCKS])

  def instructions(self, variation):
    n = NUMBERS[self.check_variation(variation)]
    return (f"pick up the block with the number {n}", f"grasp the {n} numbered block and lift",
            f"lift the {n} numbered block")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    xy = placement.sample_separated(rng_xy, len(BLOCKS), SPAWN_LOW, SPAWN_HIGH, 0.2)
    yaw = jax.random.uniform(rng_yaw, (len(BLOCKS),), minval=-jnp.pi, maxval=jnp.pi)
    centres = jnp.concatenate([xy, jnp.full((len(BLOCKS), 1), TABLE_Z + CUBE_HALF)], axis=1)
    qpos = init.qpos
    for k, adr in enumerate(self._qpos):
      qpos = set_free_pose(qpos, adr, centres[k], transforms.yaw_quat(yaw[k]))
    return init.replace(qpos=qpos, task=NumberedState(blocks=centres, yaws=yaw))

  def evaluate(self, d, episode):
    body = self._bodies[episode.variation]
    region = episode.task.blocks[episode.variation] + jnp.array([0.0, 0.0, LIFT])
    held = self.attached_body(d) == body
    inside = jnp.all(jnp.abs(d.xpos[body] - region) <= jnp.asarray(REGION_HALF))
    return held & inside, episode

  def expert(self, episode):
    s = episode.task
    block, yaw = s.blocks[episode.variation], grasp_yaw(s.yaws[episode.variation])
    return pad_plan([action(block + jnp.array([0.0, 0.0, 0.09]), 1.0, yaw), action(block, 0.0, yaw),
                     action(block + jnp.array([0.0, 0.0, LIFT]), 0.0, yaw)], self.max_steps)
