"""take_toilet_roll_off_stand: slide the toilet roll off its holder (RLBench `take_toilet_roll_off_stand`).

A static stand (an 8 cm base disc, a 25 cm post and a horizontal 10 cm spindle at 24 cm) at a random
spot with a yaw in [-180, 45] degrees; a free toilet roll (7 cm long, 6.5 cm across, 0.1 kg) hangs
on the spindle. One variation. Success: the roll's centre has left the holder region (8 x 3.5 x
3.5 cm, centred where the roll hangs at reset).

The expert comes down on the roll from 6 cm above, grips it across the spindle, lifts it 8 mm off
the spindle and slides it 12 cm along the spindle, past its free end.
Differences from RLBench: the roll is a square tube of boxes (one drawn cylinder) and the spindle
collides as a box, so the roll hangs flat and cannot spin about it; only the tube's ceiling touches
the spindle (an extra contact bit) and only its side walls touch the gripper and table, so the
stand adds one contact pair. RLBench approaches along the spindle axis; ours grasps top-down.
The stand is placed so the roll's start and end stay inside the trimmed workspace.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

WORK_LOW, WORK_HIGH = (0.03, -0.24), (0.37, 0.24)   # the roll's start and end stay in here
YAW_LOW, YAW_HIGH = -jnp.pi, jnp.pi / 4
SPINDLE_Z, SPINDLE_HALF = 0.24, (0.05, 0.008, 0.008)  # spindle box, from the post along the stand's +x
SPINDLE_START = 0.01
ROLL_HALF_LENGTH, ROLL_RADIUS, ROLL_INNER = 0.035, 0.0325, 0.015
ROLL_ALONG = 0.055                                     # roll centre along the spindle from the post
ROLL_Z = SPINDLE_Z + SPINDLE_HALF[2] - ROLL_INNER      # roll centre above the table, hanging on the spindle
LIFT, SLIDE = 0.008, 0.12
REGION_HALF = (0.04, 0.0175, 0.0175)                   # in the stand's frame, centred on the rest pose
_SPINDLE_BIT = 16


def _stand_xml() -> str:
  vis, metal = collision_attrs("visual"), "0.75 0.75 0.78 1"
  length = SPINDLE_HALF[0] * 2
  return (
      f'<body name="roll_stand" pos="0 0 {TABLE_Z}">'
      f'<geom type="cylinder" size="0.04 0.005" pos="0 0 0.005" rgba="0.3 0.3 0.32 1" {vis}/>'
      f'<geom type="capsule" size="0.01 {SPINDLE_Z / 2:.4f}" pos="0 0 {SPINDLE_Z / 2:.4f}" rgba="{metal}" {vis}/>'
      f'<geom type="capsule" size="0.008 {length / 2}" pos="{SPINDLE_START + length / 2} 0 {SPINDLE_Z}" '
      f'euler="0 1.5708 0" rgba="{metal}" {vis}/>'
      f'<geom type="box" size="{SPINDLE_HALF[0]} {SPINDLE_HALF[1]} {SPINDLE_HALF[2]}" '
      f'pos="{SPINDLE_START + length / 2} 0 {SPINDLE_Z}" rgba="0 0 0 0" group="3" '
      f'contype="{_SPINDLE_BIT}" conaffinity="0"/>'
      f'</body>')


def _roll_xml() -> str:
  """Body frame: origin at the roll's centre, +x along its axis."""
  vis, obj = collision_attrs("visual"), collision_attrs("object")
  wall = (ROLL_RADIUS - ROLL_INNER) / 2
  mid = ROLL_INNER + wall
  sides = "".join(
      f'<geom type="box" size="{ROLL_HALF_LENGTH} {wall} {ROLL_RADIUS}" pos="0 {sign * mid} 0" mass="0.035" '
      f'rgba="0 0 0 0" group="3" friction="1 0.01 0.001" {obj}/>' for sign in (-1, 1))
  return (
      f'<body name="toilet_roll" pos="{ROLL_ALONG} 0 {TABLE_Z + ROLL_Z}"><freejoint name="toilet_roll"/>'
      f'<geom type="cylinder" size="{ROLL_RADIUS} {ROLL_HALF_LENGTH}" euler="0 1.5708 0" rgba="0.96 0.96 0.93 1" '
      f'mass="0" {vis}/>'
      f'<geom type="cylinder" size="0.014 {ROLL_HALF_LENGTH + 0.001}" euler="0 1.5708 0" rgba="0.6 0.45 0.3 1" '
      f'mass="0" {vis}/>'
      f'{sides}'
      f'<geom type="box" size="{ROLL_HALF_LENGTH} {ROLL_INNER} {wall}" pos="0 0 {mid}" mass="0.015" rgba="0 0 0 0" '
      f'group="3" contype="0" conaffinity="{_SPINDLE_BIT}"/>'
      f'<geom type="box" size="{ROLL_HALF_LENGTH} {ROLL_INNER} {wall}" pos="0 0 {-mid}" mass="0.015" rgba="0 0 0 0" '
      f'group="3" {vis}/>'
      f'<site name="toilet_roll" size="0.005" rgba="0 0 0 0" group="4"/></body>')


@struct.dataclass
class RollState:
  roll: jax.Array   # (3,) roll centre at reset
  yaw: jax.Array    # () stand yaw: the spindle points along (cos, sin)


def _fold_half_turn(yaw):
  """Folds a yaw into [-pi/2, pi/2): a grip across the roll is the same turned by pi."""
  return jnp.mod(yaw + jnp.pi / 2, jnp.pi) - jnp.pi / 2


@register
class TakeToiletRollOffStand(Task):
  name = "take_toilet_roll_off_stand"
  variation_count = 1
  max_steps = 4

  def objects(self):
    return SceneObjects(worldbody=_stand_xml() + _roll_xml(), graspables=(Graspable("toilet_roll", "toilet_roll"),))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("toilet_roll")
    self._roll = scene.body_id("toilet_roll")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("take toilet roll off stand", "slide the toilet paper of its stand and set it down",
            "place the roll onto the table", "get the toilet paper roll and then leave it on the table",
            "remove the toilet roll from the holder", "get the toilet paper",
            "grasping the end of the roll, pull if off of the stand, and set it on the table")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    yaw = jax.random.uniform(rng_yaw, (), minval=YAW_LOW, maxval=YAW_HIGH)
    axis = jnp.array([jnp.cos(yaw), jnp.sin(yaw)])
    # The roll travels from ROLL_ALONG to ROLL_ALONG + SLIDE along the spindle; both ends stay in the box.
    ends = jnp.stack([ROLL_ALONG * axis, (ROLL_ALONG + SLIDE) * axis])
    low = jnp.asarray(WORK_LOW) - jnp.min(ends, axis=0)
    high = jnp.asarray(WORK_HIGH) - jnp.max(ends, axis=0)
    post = jax.random.uniform(rng_xy, (2,), minval=low, maxval=high)
    quat = transforms.yaw_quat(yaw)
    episode = place_body(init, self.scene.body_id("roll_stand"), jnp.append(post, TABLE_Z), quat)
    roll = jnp.append(post + ROLL_ALONG * axis, TABLE_Z + ROLL_Z)
    qpos = set_free_pose(episode.qpos, self._qpos, roll, quat)
    return episode.replace(qpos=qpos, task=RollState(roll=roll, yaw=yaw))

  def evaluate(self, d, episode):
    s = episode.task
    offset = transforms.to_yaw_frame(s.roll, s.yaw, d.xpos[self._roll])
    return ~jnp.all(jnp.abs(offset) <= jnp.asarray(REGION_HALF)), episode

  def expert(self, episode):
    s = episode.task
    yaw = _fold_half_turn(s.yaw)
    lifted = s.roll + jnp.array([0.0, 0.0, LIFT])
    slid = lifted + SLIDE * jnp.array([jnp.cos(s.yaw), jnp.sin(s.yaw), 0.0])
    return pad_plan([action(s.roll + jnp.array([0.0, 0.0, 0.06]), 1.0, yaw), action(s.roll, 0.0, yaw),
                     action(lifted, 0.0, yaw), action(slid, 0.0, yaw)], self.max_steps)
