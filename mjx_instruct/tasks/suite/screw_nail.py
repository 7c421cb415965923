"""screw_nail: pick up the screwdriver and turn the screw in the block with it (RLBench `screw_nail`).

A static block (20 x 10 x 10 cm) at a random spot in front of the robot with a yaw of +-30 degrees; on its top, a
screw on a vertical hinge (0-100 degrees, damped, positive anticlockwise seen from above) whose head carries a
slot formed by two 2 mm bars 5 mm apart, and a screwdriver (12 cm, 67 g: a 2.4 x 2.4 x 4 cm handle, a drawn-only
shaft and a 14 x 2 mm blade) hanging in a stand, handle up. Variations: 1. Success: the screwdriver has been
grasped, and the screw has turned more than 1.4 rad (80 degrees).

The expert comes down over the handle, grasps it, lifts the screwdriver 10 cm out of its stand, carries it
over the screw with the blade along the slot, lowers the blade 5 mm into the slot and turns the hand 100 degrees
anticlockwise; the blade pushes the bars round and the screw turns with them.
Differences from RLBench: RLBench's screwdriver lies on the block and is grasped from the side, then turned
tip-down; our IK cannot reliably reach a level hand that low, so the screwdriver stands handle-up in a stand
(the handle rests on its plate) and every grasp is top-down; the lift is 10 cm (RLBench: 7.5) so that the
blade clears the plate. The screw turns by contact of the blade with the slot's bars (the blade touches only
them, the handle only the plate, the table and the gripper), so the blade turns about 12 degrees in the 5 mm
slot before it bites; the expert therefore turns 100 degrees (RLBench: 90).
The screw does not sink as it turns (MJX has no threads). The block's yaw is limited to +-30 degrees (RLBench:
+-90), and blade and slot lie 50 degrees clockwise of the block's long axis, to keep the turn inside the
wrist's range. The block and the stand do not collide with the gripper, which passes through them.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, TASK_PAIR, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

BLOCK_HALF = np.array([0.1, 0.05, 0.05])
BLOCK_TOP = 2 * BLOCK_HALF[2]
STAND_HEIGHT = 0.09                                # the stand's plate above the block top: the blade hangs below it
HANDLE_HALF = np.array([0.012, 0.012, 0.02])
BLADE_HALF = np.array([0.007, 0.001, 0.005])       # along the slot, across it, along the tool
TOOL_LENGTH = 0.1                                  # from the handle's centre to the blade's tip
TOOL_AT = np.array([-0.05, -0.02])                 # the stand, block frame
SCREW_AT = np.array([0.04, 0.025])
BLADE_YAW = np.radians(-50.0)                      # the blade's and the slot's directions, from the block's x axis;
                                                   # the anticlockwise turn then runs through the wrist's middle
HEAD_TOP = 0.019                                   # above the block top
BAR_HALF = np.array([0.01, 0.0015, 0.003])
SLOT_HALF_GAP = 0.0025
SCREW_RANGE = np.radians(100.0)
MIN_TURN = 1.4
SPAWN_LOW, SPAWN_HIGH = (0.15, -0.1), (0.25, 0.1)
MAX_YAW = np.radians(30.0)
PREGRASP = 0.05
LIFT = 0.1                                         # the blade's tip then clears the stand's plate
HOVER = 0.03                                       # the blade's tip above the slot before it goes in
INSERT = 0.005                                     # how deep the blade goes between the bars
TURN = np.radians(100.0)
# The blade and the slot's bars touch only each other, through a contact bit of their own.
_BLADE_CONTACT = f'contype="{TASK_PAIR}" conaffinity="0"'
_BAR_CONTACT = f'contype="0" conaffinity="{TASK_PAIR}"'
_OBJECTS_ONLY = f'contype="0" conaffinity="{CONTYPE["object"]}"'


def _values(v) -> str:
  return " ".join(f"{x:.5f}" for x in v)


def _block_xml() -> str:
  metal, wood = 'rgba="0.7 0.7 0.72 1"', 'rgba="0.55 0.38 0.22 1"'
  vis = collision_attrs("visual")
  bars = "".join(f'<geom type="box" size="{_values(BAR_HALF)}" pos="0 {side * (SLOT_HALF_GAP + BAR_HALF[1])} '
                 f'{HEAD_TOP + BAR_HALF[2]}" {metal} {_BAR_CONTACT}/>' for side in (-1, 1))
  screw = (f'<body name="screw" pos="{SCREW_AT[0]} {SCREW_AT[1]} {BLOCK_TOP}" euler="0 0 {BLADE_YAW}">'
           f'<joint name="screw" type="hinge" axis="0 0 1" range="0 {SCREW_RANGE}" damping="0.02" armature="0.001"/>'
           f'<geom type="cylinder" size="0.003 0.0075" pos="0 0 0.0075" {metal} {vis}/>'
           f'<geom type="cylinder" size="0.008 0.002" pos="0 0 {HEAD_TOP - 0.002}" {metal} {vis}/>{bars}</body>')
  # The stand: a plate on a post; the handle rests on the plate (only they touch), the shaft hangs through it.
  stand_top = BLOCK_TOP + STAND_HEIGHT
  stand = (f'<geom type="box" size="0.02 0.02 0.002" pos="{TOOL_AT[0]} {TOOL_AT[1]} {stand_top - 0.002}" {wood} '
           f'{_OBJECTS_ONLY}/>'
           f'<geom type="box" size="0.004 0.004 {STAND_HEIGHT / 2}" pos="{TOOL_AT[0] - 0.016} {TOOL_AT[1]} '
           f'{BLOCK_TOP + STAND_HEIGHT / 2}" {wood} {vis}/>')
  return (f'<body name="block" pos="0.2 0 {TABLE_Z}">'
          f'<geom type="box" size="{_values(BLOCK_HALF)}" pos="0 0 {BLOCK_HALF[2]}" {wood} {vis}/>{stand}{screw}</body>')


def _screwdriver_xml() -> str:
  shaft_half = (TOOL_LENGTH - HANDLE_HALF[2] - 2 * BLADE_HALF[2]) / 2
  return (f'<body name="screwdriver" pos="0 0 {TABLE_Z + BLOCK_TOP + STAND_HEIGHT + HANDLE_HALF[2]}">'
          f'<freejoint name="screwdriver"/>'
          f'<geom type="box" size="{_values(HANDLE_HALF)}" mass="0.06" rgba="0.85 0.15 0.1 1" '
          f'friction="1 0.01 0.001" {collision_attrs("object")}/>'
          f'<geom type="box" size="0.003 0.003 {shaft_half}" pos="0 0 {-HANDLE_HALF[2] - shaft_half}" mass="0.005" '
          f'rgba="0.75 0.75 0.78 1" {collision_attrs("visual")}/>'
          f'<geom type="box" size="{_values(BLADE_HALF)}" pos="0 0 {BLADE_HALF[2] - TOOL_LENGTH}" mass="0.002" '
          f'rgba="0.75 0.75 0.78 1" {_BLADE_CONTACT}/>'
          f'<site name="screwdriver_grasp" size="0.004" rgba="0 0 0 0" group="4"/></body>')


@struct.dataclass
class ScrewState:
  tool: jax.Array       # (3,) the handle's centre at reset
  head: jax.Array       # (3,) the centre of the screw head's top, between the bars
  blade_yaw: jax.Array  # () the blade's (and the slot's) direction at reset
  grasped: jax.Array    # () bool: the screwdriver has been grasped


@register
class ScrewNail(Task):
  name = "screw_nail"
  variation_count = 1
  max_steps = 6

  def objects(self):
    return SceneObjects(worldbody=_block_xml() + _screwdriver_xml(),
                        graspables=(Graspable("screwdriver", "screwdriver_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._tool = scene.body_id("screwdriver")
    self._tool_qpos = scene.joint_qpos("screwdriver")
    self._screw_qpos = scene.joint_qpos("screw")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("screw the nail in to the block", "pick up the screwdriver and screw in the protruding nail",
            "grasping the screw driver by its handle, slide its tip into the groove on the end of the nail, and "
            "rotate the screw driver in an anti clockwise direction around the vertical axis",
            "lift the screwdriver up by its handle, lower its tip into the protruding nail, and screw in the nail")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH))
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
    block = jnp.append(xy, TABLE_Z)
    quat = transforms.yaw_quat(yaw)
    episode = place_body(init, self.scene.body_id("block"), block, quat)
    on_block = lambda x, y, z: block + transforms.quat_rotate(quat, jnp.array([x, y, z]))
    tool = on_block(*TOOL_AT, BLOCK_TOP + STAND_HEIGHT + HANDLE_HALF[2])
    blade_yaw = yaw + BLADE_YAW
    qpos = set_free_pose(episode.qpos, self._tool_qpos, tool, transforms.yaw_quat(blade_yaw))
    return episode.replace(qpos=qpos, task=ScrewState(
        tool=tool, head=on_block(*SCREW_AT, BLOCK_TOP + HEAD_TOP), blade_yaw=blade_yaw, grasped=jnp.bool_(False)))

  def evaluate(self, d, episode):
    s = episode.task
    grasped = s.grasped | (self.attached_body(d) == self._tool)
    return grasped & (d.qpos[self._screw_qpos] > MIN_TURN), episode.replace(task=s.replace(grasped=grasped))

  def expert(self, episode):
    return self.plan(episode.task, TURN, INSERT)

  def plan(self, s: ScrewState, turn, insert):
    """Grasp the handle from above, lift the screwdriver out of its stand, hang it over the slot, lower it until
    `insert` m of blade is between the bars and turn the hand `turn` rad anticlockwise."""
    over = s.head + jnp.array([0.0, 0.0, TOOL_LENGTH])      # the TCP with the blade's tip on the head
    inserted = over + jnp.array([0.0, 0.0, 2 * BAR_HALF[2] - insert])
    up = jnp.array([0.0, 0.0, 1.0])
    # The hand grasps square to the handle, so the blade lies along the hand's x axis, as the slot does.
    return pad_plan([
        action(s.tool + PREGRASP * up, 1.0, s.blade_yaw), action(s.tool, 0.0, s.blade_yaw),
        action(s.tool + LIFT * up, 0.0, s.blade_yaw),
        action(over + (2 * BAR_HALF[2] + HOVER) * up, 0.0, s.blade_yaw), action(inserted, 0.0, s.blade_yaw),
        action(inserted, 0.0, s.blade_yaw + turn)], self.max_steps)
