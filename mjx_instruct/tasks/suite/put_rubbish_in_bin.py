"""put_rubbish_in_bin: drop the crumpled paper into the bin, leaving the tomatoes (RLBench `put_rubbish_in_bin`).

A static bin (a 20 cm x 19 cm octagonal tube), a free ball of crumpled paper and two tomatoes
(6.6 cm, static and non-colliding: visual distractors only, as in RLBench). The bin and the three
objects are resampled at least 17 cm apart; RLBench's three layouts (the rubbish swapped with
tomato 1, with tomato 2, or with neither) are covered by resampling every spot. One variation.
Success: the rubbish is inside a cylinder (radius 7 cm, 6 cm tall) at the bottom of the bin.

The expert grasps the rubbish from 8 cm above, lifts it to 25 cm, opens 6 cm over the bin's rim
and then moves up 5 cm, which gives the paper time to fall.
Differences from RLBench: the paper is a 6 x 5 x 4 cm box with two drawn lumps (RLBench's mesh
is about 9 x 8 x 4 cm, wider than our gripper opens); the bin's floor and four inner walls
(drawn as eight panels) touch only free objects (an extra contact bit), so the gripper passes
through them and they add few contact pairs.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONAFFINITY, CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import placement
from mjx_instruct.tasks.base import Task, action, grasp_yaw, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

SPAWN_LOW, SPAWN_HIGH = (0.02, -0.26), (0.36, 0.26)
BIN_RADIUS, BIN_HEIGHT = 0.10, 0.19
BIN_INNER_HALF = 0.085
RUBBISH_HALF = (0.03, 0.025, 0.02)
TOMATO_RADIUS = 0.033
DROP_HEIGHT = BIN_HEIGHT + 0.06
REGION_RADIUS, REGION_HEIGHT = 0.07, 0.06
_BIN_BIT = 16
_BIN = f'contype="{_BIN_BIT}" conaffinity="0"'


def _bin_xml() -> str:
  vis, colour = collision_attrs("visual"), "0.35 0.4 0.45 1"
  panel_half = BIN_RADIUS * np.tan(np.pi / 8) + 0.003
  panels = "".join(
      f'<geom type="box" size="0.004 {panel_half:.4f} {BIN_HEIGHT / 2}" '
      f'pos="{BIN_RADIUS * np.cos(a):.4f} {BIN_RADIUS * np.sin(a):.4f} {BIN_HEIGHT / 2}" '
      f'euler="0 0 {a:.4f}" rgba="{colour}" {vis}/>'
      for a in np.arange(8) * np.pi / 4)
  walls = "".join(
      f'<geom type="box" size="0.005 {BIN_INNER_HALF} {BIN_HEIGHT / 2}" '
      f'pos="{(BIN_INNER_HALF + 0.005) * np.cos(a):.4f} {(BIN_INNER_HALF + 0.005) * np.sin(a):.4f} '
      f'{BIN_HEIGHT / 2}" euler="0 0 {a:.4f}" rgba="0 0 0 0" group="3" {_BIN}/>'
      for a in np.arange(4) * np.pi / 2)
  floor = f'<geom type="box" size="{BIN_INNER_HALF} {BIN_INNER_HALF} 0.005" pos="0 0 0.005" rgba="0.2 0.22 0.25 1" {_BIN}/>'
  return f'<body name="bin" pos="0 0 {TABLE_Z}">{panels}{walls}{floor}</body>'


def _rubbish_xml() -> str:
  hx, hy, hz = RUBBISH_HALF
  paper, vis = "0.9 0.9 0.82 1", collision_attrs("visual")
  collides = f'contype="{CONTYPE["object"]}" conaffinity="{CONAFFINITY["object"] | _BIN_BIT}"'
  return (f'<body name="rubbish" pos="0 0 {TABLE_Z + hz}"><freejoint name="rubbish"/>'
          f'<geom name="rubbish" type="box" size="{hx} {hy} {hz}" mass="0.02" rgba="{paper}" {collides}/>'
          f'<geom type="ellipsoid" size="0.018 0.016 0.012" pos="0.012 0.008 {hz - 0.004}" rgba="{paper}" {vis}/>'
          f'<geom type="ellipsoid" size="0.016 0.018 0.012" pos="-0.01 -0.01 {hz - 0.006}" rgba="0.84 0.84 0.76 1" {vis}/>'
          f'<site name="rubbish_grasp" size="0.005" rgba="0 0 0 0" group="4"/></body>')


def _tomato_xml(name: str) -> str:
  return (f'<body name="{name}" pos="0 0 {TABLE_Z + TOMATO_RADIUS}">'
          f'<geom type="sphere" size="{TOMATO_RADIUS}" rgba="0.85 0.1 0.05 1" {collision_attrs("visual")}/>'
          f'<geom type="box" size="0.008 0.008 0.003" pos="0 0 {TOMATO_RADIUS}" rgba="0.1 0.5 0.1 1" '
          f'{collision_attrs("visual")}/></body>')


@struct.dataclass
class RubbishState:
  rubbish: jax.Array      # (3,) rubbish centre at reset
  rubbish_yaw: jax.Array  # ()
  bin: jax.Array          # (3,) bin centre on the table


@register
class PutRubbishInBin(Task):
  name = "put_rubbish_in_bin"
  variation_count = 1
  max_steps = 6

  def objects(self):
    return SceneObjects(worldbody=_bin_xml() + _rubbish_xml() + _tomato_xml("tomato1") + _tomato_xml("tomato2"),
                        graspables=(Graspable("rubbish", "rubbish_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("rubbish")
    self._rubbish = scene.body_id("rubbish")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("put rubbish in bin", "drop the rubbish into the bin",
            "pick up the rubbish and leave it in the trash can",
            "throw away the trash, leaving any other objects alone", "chuck way any rubbish on the table rubbish")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    # Spot 0 is the bin's, then the rubbish and the two tomatoes.
    xy = placement.sample_separated(rng_xy, 4, SPAWN_LOW, SPAWN_HIGH, 0.17)
    yaw = jax.random.uniform(rng_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
    bin_pos = jnp.append(xy[0], TABLE_Z)
    rubbish = jnp.append(xy[1], TABLE_Z + RUBBISH_HALF[2])
    episode = place_body(init, self.scene.body_id("bin"), bin_pos)
    for k, tomato in ((2, "tomato1"), (3, "tomato2")):
      episode = place_body(episode, self.scene.body_id(tomato), jnp.append(xy[k], TABLE_Z + TOMATO_RADIUS))
    qpos = set_free_pose(episode.qpos, self._qpos, rubbish, transforms.yaw_quat(yaw))
    return episode.replace(qpos=qpos, task=RubbishState(rubbish=rubbish, rubbish_yaw=yaw, bin=bin_pos))

  def evaluate(self, d, episode):
    offset = d.xpos[self._rubbish] - episode.task.bin
    inside = (jnp.linalg.norm(offset[:2]) < REGION_RADIUS) & (offset[2] >= 0.0) & (offset[2] <= REGION_HEIGHT)
    return inside, episode

  def expert(self, episode):
    s = episode.task
    yaw = grasp_yaw(s.rubbish_yaw)
    drop = s.bin + jnp.array([0.0, 0.0, DROP_HEIGHT])
    return pad_plan([action(s.rubbish + jnp.array([0.0, 0.0, 0.08]), 1.0, yaw), action(s.rubbish, 0.0, yaw),
                     action(s.rubbish.at[2].set(TABLE_Z + 0.25), 0.0, yaw), action(drop, 1.0, yaw),
                     action(drop + jnp.array([0.0, 0.0, 0.05]), 1.0, yaw)], self.max_steps)
