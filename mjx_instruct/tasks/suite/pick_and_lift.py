"""pick_and_lift: grasp the cube of the named colour and lift it into the target sphere (RLBench `pick_and_lift`).

A target cube and two distractors (5 cm, 0.125 kg) resampled at least 10 cm apart; a visual
target sphere (8 cm) at 23-25 cm above the table over a random spot of the same plane.
Success: the target cube is grasped and its centre is inside the sphere.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import colors, fixtures, placement
from mjx_instruct.tasks.base import Task, action, grasp_yaw, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register

SPAWN_LOW, SPAWN_HIGH = (0.02, -0.26), (0.36, 0.26)
CUBE_HALF = 0.025
CUBES = ("target_block", "distractor0", "distractor1")


def cube_xml(name: str, half: float = CUBE_HALF, mass: float = 0.125) -> str:
  """A free cube with a grasp site at its centre."""
  return (f'<body name="{name}" pos="0 0 {TABLE_Z + half}"><freejoint name="{name}"/>'
          f'<geom name="{name}" type="box" size="{half} {half} {half}" mass="{mass}" rgba="1 1 1 1" '
          f'friction="1 0.01 0.001" {collision_attrs("object")}/>'
          f'<site name="{name}_grasp" size="0.005" rgba="0 0 0 0" group="4"/></body>')


@struct.dataclass
class PickState:
  block: jax.Array       # (3,) target cube centre at reset
  block_yaw: jax.Array   # ()
  goal: jax.Array        # (3,) sphere centre


@register
class PickAndLift(Task):
  name = "pick_and_lift"
  variation_count = 20
  max_steps = 6

  def objects(self):
    return SceneObjects(
        worldbody="".join(cube_xml(c) for c in CUBES) + fixtures.marker_xml("goal", "sphere", "0.04", "1 0 0 0.35"),
        graspables=tuple(Graspable(c, f"{c}_grasp") for c in CUBES))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = [scene.joint_qpos(c) for c in CUBES]
    self._target_body = scene.body_id("target_block")

  def instructions(self, variation):
    c = colors.COLOR_NAMES[self.check_variation(variation)]
    return (f"pick up the {c} block and lift it up to the target", f"grasp the {c} block to the target",
            f"lift the {c} block up to the target")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw, rng_goal, rng_h, rng_col = jax.random.split(rng, 5)
    xy = placement.sample_separated(rng_xy, len(CUBES), SPAWN_LOW, SPAWN_HIGH, 0.1)
    yaw = jax.random.uniform(rng_yaw, (len(CUBES),), minval=-jnp.pi, maxval=jnp.pi)
    qpos = init.qpos
    for k, adr in enumerate(self._qpos):
      qpos = set_free_pose(qpos, adr, jnp.append(xy[k], TABLE_Z + CUBE_HALF), transforms.yaw_quat(yaw[k]))
    goal_xy = jax.random.uniform(rng_goal, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH))
    goal = jnp.append(goal_xy, TABLE_Z + jax.random.uniform(rng_h, (), minval=0.23, maxval=0.25))
    others = placement.sample_distinct(rng_col, 2, len(colors.COLOR_NAMES), variation)
    rgb = jnp.asarray(colors.COLOR_RGB)[jnp.concatenate([variation[None], others])]
    rgba = init.geom_rgba.at[jnp.array([self.scene.geom_id(c) for c in CUBES]), :3].set(rgb)
    return init.replace(qpos=qpos, body_pos=init.body_pos.at[self.scene.body_id("goal")].set(goal),
                        geom_rgba=rgba,
                        task=PickState(block=jnp.append(xy[0], TABLE_Z + CUBE_HALF), block_yaw=yaw[0], goal=goal))

  def evaluate(self, d, episode):
    held = self.attached_body(d) == self._target_body
    in_goal = jnp.linalg.norm(d.xpos[self._target_body] - episode.task.goal) < 0.04
    return held & in_goal, episode

  def expert(self, episode):
    s = episode.task
    yaw = grasp_yaw(s.block_yaw)
    up = jnp.array([0.0, 0.0, 0.043])
    return pad_plan([action(s.block + up, 1.0, yaw), action(s.block, 0.0, yaw),
                     action(s.block + up, 0.0, yaw), action(s.goal, 0.0, yaw)], self.max_steps)
