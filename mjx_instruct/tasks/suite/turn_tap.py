"""turn_tap: turn the left or the right tap handle a quarter turn (RLBench `turn_tap`).

A static tap (a base with a spout between two handles 20 cm apart, drawn only) placed at a random
spot in front of the robot with a yaw of +-15 degrees; each handle (a knob on a cross) turns on a
damped vertical hinge. Left is the robot's left (+y). Variations: which handle (2). Success: the
chosen handle has turned more than 90 degrees (1.57 rad) either way.

The expert grasps the chosen knob from above, the TCP on the hinge axis (closing attaches the
handle, as RLBench attaches grasped parts), and turns the hand 110 degrees clockwise about the
vertical, which turns the handle with it.
Differences from RLBench: RLBench's scene model is not available; this design follows its task
definition (two handles on vertical hinges, the 90 degree test, a grasp then a turn). The handle's
knob (2.4 x 2.4 x 4 cm box) is the only colliding part; the cross below it is drawn only.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, gripper_wordings, pad_plan, place_body
from mjx_instruct.tasks.registry import register

SIDES = ("left", "right")
HANDLE_Y = (0.1, -0.1)          # tap frame
KNOB_HALF, KNOB_HALF_Z = 0.012, 0.02
KNOB_CENTRE = 0.14              # above the table
TAP_LOW, TAP_HIGH = (0.28, -0.05), (0.34, 0.05)
MAX_TAP_YAW = np.pi / 12
START_YAW = np.radians(55.0)    # hand yaw at the grasp; the clockwise turn ends at -55 degrees
TURN = np.radians(110.0)
SUCCESS_ANGLE = 1.57


def _tap_xml() -> str:
  vis = collision_attrs("visual")
  chrome = 'rgba="0.75 0.76 0.8 1"'
  stem_top = KNOB_CENTRE - KNOB_HALF_Z - 0.01
  handles = "".join(
      f'<body name="{side}_handle" pos="0 {y} {stem_top}">'
      f'<joint name="{side}_tap" type="hinge" axis="0 0 1" damping="0.5"/>'
      f'<inertial pos="0 0 0.02" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>'
      f'<geom type="box" size="0.04 0.006 0.005" pos="0 0 0.005" {chrome} {vis}/>'
      f'<geom type="box" size="0.006 0.04 0.005" pos="0 0 0.005" {chrome} {vis}/>'
      f'<geom name="{side}_knob" type="box" size="{KNOB_HALF} {KNOB_HALF} {KNOB_HALF_Z}" '
      f'pos="0 0 {0.01 + KNOB_HALF_Z}" rgba="0.6 0.62 0.66 1" '
      f'{collision_attrs("articulated")}/>'
      f'<site name="{side}_knob" pos="0 0 {0.01 + KNOB_HALF_Z}" size="0.004" rgba="0 0 0 0" group="4"/>'
      f'</body>' for side, y in zip(SIDES, HANDLE_Y))
  stems = "".join(
      f'<geom type="box" size="0.012 0.012 {stem_top / 2}" pos="0 {y} {stem_top / 2}" {chrome} {vis}/>'
      for y in HANDLE_Y)
  return (f'<body name="tap" pos="0.3 0 {TABLE_Z}">'
          f'<geom type="box" size="0.04 0.14 0.01" pos="0 0 0.01" rgba="0.35 0.35 0.38 1" {vis}/>{stems}'
          f'<geom type="box" size="0.015 0.015 0.1" pos="0.01 0 0.1" {chrome} {vis}/>'
          f'<geom type="box" size="0.06 0.012 0.012" pos="-0.035 0 0.19" {chrome} {vis}/>'
          f'{handles}</body>')


@struct.dataclass
class TapState:
  knobs: jax.Array   # (2, 3) knob centres, world frame, in SIDES order


@register
class TurnTap(Task):
  name = "turn_tap"
  variation_count = 2
  max_steps = 3

  def objects(self):
    return SceneObjects(worldbody=_tap_xml(),
                        graspables=tuple(Graspable(f"{s}_handle", f"{s}_knob") for s in SIDES))

  def setup(self, scene):
    super().setup(scene)
    self._hinges = jnp.array([scene.joint_qpos(f"{s}_tap") for s in SIDES])

  def instructions(self, variation):
    side = SIDES[self.check_variation(variation)]
    return (f"turn {side} tap", f"rotate the {side} tap", f"grasp the {side} tap and turn it")

  def tuned_instructions(self, variation, style):
    """Ours, in the step-by-step form of the paper's Table 4 (which has none for this task)."""
    side = SIDES[self.check_variation(variation)]

    def text(gripper):
      if style == "tuned_short":
        return f"move {gripper} close to the {side} tap, grasp the {side} handle, then turn the {side} tap"
      return (f"move {gripper} above the {side} handle of the tap, ignoring the other handle, lower {gripper} and "
              f"close it on the {side} handle, then rotate {gripper} a quarter turn to turn the {side} tap")
    return gripper_wordings(text, style)

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    tap = jnp.append(jax.random.uniform(rng_xy, (2,), minval=jnp.array(TAP_LOW), maxval=jnp.array(TAP_HIGH)), TABLE_Z)
    quat = transforms.yaw_quat(jax.random.uniform(rng_yaw, (), minval=-MAX_TAP_YAW, maxval=MAX_TAP_YAW))
    knobs = tap + transforms.quat_rotate(quat[None], jnp.array([[0.0, y, KNOB_CENTRE] for y in HANDLE_Y]))
    return place_body(init, self.scene.body_id("tap"), tap, quat).replace(task=TapState(knobs=knobs))

  def evaluate(self, d, episode):
    return jnp.abs(d.qpos[self._hinges[episode.variation]]) > SUCCESS_ANGLE, episode

  def expert(self, episode):
    knob = episode.task.knobs[episode.variation]
    return pad_plan([action(knob + jnp.array([0.0, 0.0, 0.05]), 1.0, START_YAW), action(knob, 0.0, START_YAW),
                     action(knob, 0.0, START_YAW - TURN)], self.max_steps)
