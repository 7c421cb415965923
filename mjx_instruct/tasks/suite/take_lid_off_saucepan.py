"""take_lid_off_saucepan: lift the lid off the saucepan by its knob (RLBench `take_lid_off_saucepan`).

A static saucepan (a 22.5 cm octagonal pan, 7 cm deep, with a 22 cm handle) at a random spot and
yaw; its free lid (23 cm across, 2 cm thick, 0.3 kg) rests on the rim and carries a square knob
(5 x 5 x 2 cm) on a short stem. One variation. Success: the knob is grasped and its centre is in a
10 x 10 x 5 cm region 11.5-16.5 cm above its rest height.

The expert comes down on the knob from 4 cm above, closes on it and lifts it 14 cm (the region's
middle; RLBench lifts 12 cm, at the region's lower edge).
Differences from RLBench: the round knob is a square box (the grasp is turned with the pan's yaw);
the lid rests on one hidden box inside the pan that touches only the lid's hidden slab (an extra
contact bit), so the pan adds one contact pair; the lid and its knob are one body.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, grasp_yaw, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

SPAWN_LOW, SPAWN_HIGH = (0.06, -0.2), (0.32, 0.2)
PAN_RADIUS, PAN_HEIGHT = 0.1125, 0.07
LID_RADIUS, LID_HALF_THICK = 0.115, 0.01
KNOB_HALF = (0.025, 0.025, 0.01)
KNOB_ABOVE_LID = LID_HALF_THICK + 0.012 + KNOB_HALF[2]  # knob centre above the lid centre (12 mm stem)
KNOB_REST_Z = PAN_HEIGHT + LID_HALF_THICK + KNOB_ABOVE_LID  # above the table
LIFT = 0.14
REGION_HALF = (0.05, 0.05, 0.025)
REGION_ABOVE_REST = 0.14   # region centre above the knob's rest height (11.5-16.5 cm)
_PAN_BIT = 16


def _pan_xml() -> str:
  vis, metal = collision_attrs("visual"), "0.55 0.57 0.6 1"
  panel_half = PAN_RADIUS * np.tan(np.pi / 8) + 0.002
  panels = "".join(
      f'<geom type="box" size="0.003 {panel_half:.4f} {PAN_HEIGHT / 2}" '
      f'pos="{PAN_RADIUS * np.cos(a):.4f} {PAN_RADIUS * np.sin(a):.4f} {PAN_HEIGHT / 2}" '
      f'euler="0 0 {a:.4f}" rgba="{metal}" {vis}/>'
      for a in np.arange(8) * np.pi / 4)
  floor = f'<geom type="cylinder" size="{PAN_RADIUS} 0.003" pos="0 0 0.003" rgba="0.3 0.3 0.32 1" {vis}/>'
  handle = (f'<geom type="box" size="0.11 0.014 0.008" pos="{PAN_RADIUS + 0.11:.4f} 0 {PAN_HEIGHT - 0.012}" '
            f'rgba="0.1 0.1 0.1 1" {vis}/>')
  # The lid's only support: touches the lid's slab and nothing else, so the gripper passes through it.
  support = (f'<geom type="box" size="0.06 0.06 {PAN_HEIGHT / 2}" pos="0 0 {PAN_HEIGHT / 2}" '
             f'rgba="0 0 0 0" group="3" contype="{_PAN_BIT}" conaffinity="0"/>')
  return f'<body name="saucepan" pos="0 0 {TABLE_Z}">{panels}{floor}{handle}{support}</body>'


def _lid_xml() -> str:
  """Body frame: origin at the lid's centre."""
  vis, glass = collision_attrs("visual"), "0.7 0.75 0.8 1"
  hx, hy, hz = KNOB_HALF
  return (
      f'<body name="lid" pos="0 0 {TABLE_Z + PAN_HEIGHT + LID_HALF_THICK}"><freejoint name="lid"/>'
      f'<geom type="cylinder" size="{LID_RADIUS} {LID_HALF_THICK}" rgba="{glass}" mass="0" {vis}/>'
      f'<geom type="box" size="0.06 0.06 {LID_HALF_THICK}" mass="0.25" rgba="0 0 0 0" group="3" '
      f'contype="0" conaffinity="{_PAN_BIT}"/>'
      f'<geom type="box" size="0.006 0.006 0.006" pos="0 0 {LID_HALF_THICK + 0.006}" rgba="0.15 0.15 0.15 1" '
      f'mass="0" {vis}/>'
      f'<geom name="lid_knob" type="box" size="{hx} {hy} {hz}" pos="0 0 {KNOB_ABOVE_LID}" mass="0.05" '
      f'rgba="0.12 0.12 0.12 1" friction="1 0.01 0.001" {collision_attrs("object")}/>'
      f'<site name="lid_knob" pos="0 0 {KNOB_ABOVE_LID}" size="0.005" rgba="0 0 0 0" group="4"/>'
      f'</body>')


@struct.dataclass
class LidState:
  knob: jax.Array   # (3,) knob centre at reset
  yaw: jax.Array    # () the pan's (and lid's) yaw


@register
class TakeLidOffSaucepan(Task):
  name = "take_lid_off_saucepan"
  variation_count = 1
  max_steps = 4

  def objects(self):
    return SceneObjects(worldbody=_pan_xml() + _lid_xml(), graspables=(Graspable("lid", "lid_knob"),))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("lid")
    self._lid = scene.body_id("lid")
    self._knob = scene.site_id("lid_knob")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("take lid off the saucepan", "using the handle, lift the lid off of the pan", "remove the lid from the pan",
            "grip the saucepan's lid and remove it from the pan", "leave the pan open", "uncover the saucepan")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH))
    yaw = jax.random.uniform(rng_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
    quat = transforms.yaw_quat(yaw)
    episode = place_body(init, self.scene.body_id("saucepan"), jnp.append(xy, TABLE_Z), quat)
    qpos = set_free_pose(episode.qpos, self._qpos, jnp.append(xy, TABLE_Z + PAN_HEIGHT + LID_HALF_THICK), quat)
    return episode.replace(qpos=qpos, task=LidState(knob=jnp.append(xy, TABLE_Z + KNOB_REST_Z), yaw=yaw))

  def evaluate(self, d, episode):
    region = episode.task.knob + jnp.array([0.0, 0.0, REGION_ABOVE_REST])
    inside = jnp.all(jnp.abs(d.site_xpos[self._knob] - region) <= jnp.asarray(REGION_HALF))
    return (self.attached_body(d) == self._lid) & inside, episode

  def expert(self, episode):
    knob, yaw = episode.task.knob, grasp_yaw(episode.task.yaw)
    return pad_plan([action(knob + jnp.array([0.0, 0.0, 0.04]), 1.0, yaw), action(knob, 0.0, yaw),
                     action(knob + jnp.array([0.0, 0.0, LIFT]), 0.0, yaw)], self.max_steps)
