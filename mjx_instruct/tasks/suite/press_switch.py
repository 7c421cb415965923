"""press_switch: flick the switch on the wall (RLBench `press_switch`).

A static wall panel (40 x 2 x 45 cm, drawn only) facing the robot with a random spot and a yaw
of +-20 degrees, and a switch lever (5 cm long, 1.6 x 4 cm section) on a vertical hinge on the
wall's face at 26 cm height, range 0-60 degrees: it starts 30 degrees to the robot's right of
the wall normal and flicks over to 30 degrees left. Variations: 1. The expert points the closed
hand at the wall beside the lever and sweeps sideways across the wall, pushing the lever over
to its stop (RLBench's sweep is 11 cm; this one ends 3 mm past the lever's stop so the hand
never rams the jammed lever). Success: the switch turned more than 1.0 rad.
RLBench's switch is a 2 x 5 x 4 cm rocker whose mesh we don't have; the lever keeps its hinge
axis, range, success angle and sideways flick.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import ROBOT_BASE, TABLE_Z, SceneObjects
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body
from mjx_instruct.tasks.registry import register

SWITCH_HEIGHT = 0.26
LEVER_LENGTH = 0.05
LEVER_HALF_THICK = 0.008
START_ANGLE = np.pi / 6     # lever yaw from the wall normal at q = 0 (towards the wall's -y)
TRAVEL = np.pi / 3          # hinge range
TURNED = 1.0                # success angle (rad)
TIP_DEPTH = 0.025           # fingertips sweep this far in front of the wall
PAD_HALF_WIDTH = 0.011      # closed finger pads: half their width, the extent along the sweep
SWEEP_START = 0.06          # fingertips start this far beside the hinge
STANDOFF = 0.08             # the hand closes this much farther from the wall
OVERSHOOT = 0.002
APPROACH_PITCH = np.pi / 4  # hand tilted down from level while pointing at the wall (flatter is out of reach)
MAX_YAW = np.radians(20.0)


def _wall_xml() -> str:
  vis = collision_attrs("visual")
  # The lever body turns about -z so that positive angles swing its tip towards the wall's +y.
  return (
      f'<body name="switch_wall" pos="0.45 0 {TABLE_Z}">'
      f'<geom type="box" size="0.01 0.2 0.225" pos="0.01 0 0.225" rgba="0.85 0.83 0.78 1" {vis}/>'
      f'<geom type="box" size="0.003 0.03 0.04" pos="-0.003 0 {SWITCH_HEIGHT}" rgba="0.95 0.95 0.95 1" {vis}/>'
      f'<body name="switch" pos="-0.006 0 {SWITCH_HEIGHT}" quat="{np.cos(START_ANGLE / 2)} 0 0 {np.sin(START_ANGLE / 2)}">'
      f'<joint name="switch" type="hinge" axis="0 0 -1" range="0 {TRAVEL}" damping="0.05" solreflimit="0.005 1"/>'
      f'<geom name="switch_lever" type="box" size="{LEVER_LENGTH / 2} {LEVER_HALF_THICK} 0.02" '
      f'pos="{-LEVER_LENGTH / 2} 0 0" mass="0.03" rgba="0.2 0.2 0.22 1" {collision_attrs("articulated")}/>'
      f'</body></body>')


@struct.dataclass
class SwitchState:
  hinge: jax.Array   # (3,) switch hinge, world frame
  quat: jax.Array    # (4,) wall orientation: x into the wall, y along it


def sweep_tips(direction):
  """Fingertip start and end (wall frame: x into the wall, y along it, origin at the hinge) of a sweep towards
  `direction` (+1: +y) * y, at the lever's mid height.

  The end is where the closed pads' leading face meets the lever at its stop on that side, plus OVERSHOOT.
  The lever's stops sit symmetrically at +-START_ANGLE, so one formula serves both directions.
  """
  touch = TIP_DEPTH * np.tan(START_ANGLE) - LEVER_HALF_THICK / np.cos(START_ANGLE) - PAD_HALF_WIDTH + OVERSHOOT
  return np.array([-TIP_DEPTH, -direction * SWEEP_START, 0.0]), np.array([-TIP_DEPTH, direction * touch, 0.0])


@register
class PressSwitch(Task):
  name = "press_switch"
  variation_count = 1
  max_steps = 4

  def objects(self):
    return SceneObjects(worldbody=_wall_xml())

  def setup(self, scene):
    super().setup(scene)
    self._hinge = scene.joint_qpos("switch")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("press switch", "turn the switch on or off", "flick the switch")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array([0.32, -0.15]), maxval=jnp.array([0.42, 0.15]))
    facing = jnp.arctan2(xy[1] - ROBOT_BASE[1], xy[0] - ROBOT_BASE[0])
    quat = transforms.yaw_quat(facing + jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW))
    wall = jnp.append(xy, TABLE_Z)
    hinge = wall + transforms.quat_rotate(quat, jnp.array([-0.006, 0.0, SWITCH_HEIGHT]))
    episode = place_body(init, self.scene.body_id("switch_wall"), wall, quat)
    return episode.replace(task=SwitchState(hinge=hinge, quat=quat))

  def evaluate(self, d, episode):
    return d.qpos[self._hinge] > TURNED, episode

  def expert(self, episode):
    return self.sweep(episode, 1)

  def sweep(self, episode, direction):
    """The flick towards `direction` (+1: the wall's +y, the way the switch turns)."""
    s = episode.task
    into_wall = transforms.quat_rotate(s.quat, jnp.array([1.0, 0.0, 0.0]))
    # Fingers close vertically: the closed pads then meet the lever with their 2.2 cm width rather
    # than one 1 cm pad, which a jammed lever could slip through.
    approach = jnp.cos(APPROACH_PITCH) * into_wall - jnp.sin(APPROACH_PITCH) * jnp.array([0.0, 0.0, 1.0])
    quat = fixtures.hand_quat(approach, jnp.array([0.0, 0.0, 1.0]))
    tcp = lambda tip: s.hinge + transforms.quat_rotate(s.quat, jnp.asarray(tip)) - fixtures.FINGERTIP_BEYOND_TCP * approach
    start, end = sweep_tips(direction)
    # The gripper closes at the end of a macro step: close it well clear of the lever first, or the
    # thin lever slips between the open fingers on the way in.
    clear = start - np.array([STANDOFF, 0.0, 0.0])
    return pad_plan([action(tcp(clear), 0.0, quat=quat), action(tcp(start), 0.0, quat=quat),
                     action(tcp(end), 0.0, quat=quat)], self.max_steps)
