"""open_wine_bottle: twist the cap off the wine bottle and lift it away (RLBench `open_wine_bottle`).

A static bottle (Ø7.5 cm body, Ø3 cm neck, 30 cm tall, drawn only) stands at a random spot in front of the
robot; its cap (2.8 x 2.8 x 0.8 cm box) sits on the mouth, on an unlimited vertical hinge and a vertical slide.
Variations: 1. Success: the hinge has turned at least 150 degrees (either way), which unscrews the cap, and the
cap is out of a cylinder region (radius 1.5 cm, 3 cm tall) standing on the mouth.

The expert comes down over the cap, grasps it from above, turns the hand 170 degrees clockwise (seen from
above), which turns the cap with it, and lifts it 7.5 cm.
Differences from RLBench: MJX has no threads, and a task cannot switch a weld off, so the screw is a hidden
catch. A foot under the cap (inside the neck, on a drawn-only stem) sits under a retainer plate, so the cap
turns freely but cannot be lifted. RLBench welds the cap to its hinge and detaches it once the hinge has turned
150 degrees; here the task latches the same event and moves the retainer out of the bottle (a per-episode
fixture pose), so from the next macro step on the cap comes off. It stays on its slide once off (RLBench's
becomes a free object): pulled by the welded grasp against the catch, a free cap tilted and slid off the mouth.
The cap weighs 1 kg (mostly its hidden foot), so that the catch's contact holds against the grasp weld. RLBench
rotates the hand 180 degrees; 170 keeps the controller's interpolation on the clockwise side. The bottle does
not collide, so the gripper passes through it.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim.collision_groups import TASK_PAIR, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body
from mjx_instruct.tasks.registry import register

MOUTH = 0.30                                  # the mouth's top above the table
BODY_RADIUS, BODY_HEIGHT = 0.0375, 0.21
NECK_RADIUS = 0.015
CAP_HALF, CAP_HALF_Z = 0.014, 0.004
MAX_LIFT = 0.2                                # the cap's slide range above the mouth
FOOT_HALF, FOOT_HALF_Z = 0.006, 0.003
RETAINER_TOP, RETAINER_BOTTOM = 0.008, 0.07   # below the mouth: thick, so the pulled foot cannot pop through
FOOT_GAP = 0.001                              # between the seated foot and the retainer
RETAINER_AWAY = np.array([0.0, 0.0, -1.0])    # where the released retainer goes: under the floor
SPAWN_LOW, SPAWN_HIGH = (0.12, -0.15), (0.3, 0.15)
PREGRASP = 0.05
GRASP_YAW = np.radians(85.0)                  # hand yaw at the grasp; the clockwise turn ends at -85 degrees
TWIST = np.radians(170.0)
UNSCREW_TURN = np.radians(150.0)
LIFT = 0.075
REGION_RADIUS, REGION_HEIGHT = 0.015, 0.03
# The foot and the retainer touch only each other, through a contact bit of their own (no other candidate pairs),
# as stiffly as the grasp weld pulls, so the hand cannot drag the foot through.
_CATCH_CONTACT = 'solref="0.01 1" solimp="0.99 0.999 0.001"'
_FOOT_CATCH = f'contype="{TASK_PAIR}" conaffinity="0" {_CATCH_CONTACT}'
_RETAINER_CATCH = f'contype="0" conaffinity="{TASK_PAIR}" {_CATCH_CONTACT}'
_FOOT_Z = -(RETAINER_BOTTOM + FOOT_GAP + FOOT_HALF_Z) - CAP_HALF_Z   # foot centre below the cap's centre


def _cap_xml() -> str:
  """The cap on its turn hinge and lift slide, with the foot that the catch holds down."""
  stem_top, stem_bottom = -CAP_HALF_Z, _FOOT_Z + FOOT_HALF_Z
  return (f'<body name="cap" pos="0 0 {MOUTH + CAP_HALF_Z}">'
          f'<joint name="cap_turn" type="hinge" axis="0 0 1" limited="false" damping="0.01"/>'
          f'<joint name="cap_lift" type="slide" axis="0 0 1" range="0 {MAX_LIFT}" damping="0.01"/>'
          f'<geom type="box" size="{CAP_HALF} {CAP_HALF} {CAP_HALF_Z}" mass="0.1" rgba="0.75 0.1 0.1 1" '
          f'friction="1 0.01 0.001" {collision_attrs("articulated")}/>'
          f'<geom type="box" size="0.003 0.003 {(stem_top - stem_bottom) / 2}" pos="0 0 {(stem_top + stem_bottom) / 2}" '
          f'mass="0.001" rgba="0.6 0.6 0.6 1" {collision_attrs("visual")}/>'
          f'<geom type="box" size="{FOOT_HALF} {FOOT_HALF} {FOOT_HALF_Z}" pos="0 0 {_FOOT_Z}" mass="0.9" '
          f'rgba="0.6 0.6 0.6 1" {_FOOT_CATCH}/>'
          f'<site name="cap_grasp" size="0.004" rgba="0 0 0 0" group="4"/></body>')


def _bottle_xml() -> str:
  vis, glass = collision_attrs("visual"), 'rgba="0.1 0.3 0.15 1"'
  shoulder = (MOUTH - BODY_HEIGHT) / 4
  return (f'<body name="bottle" pos="0.2 0 {TABLE_Z}">'
          f'<geom type="cylinder" size="{BODY_RADIUS} {BODY_HEIGHT / 2}" pos="0 0 {BODY_HEIGHT / 2}" {glass} {vis}/>'
          f'<geom type="cylinder" size="{0.6 * BODY_RADIUS} {shoulder / 2}" pos="0 0 {BODY_HEIGHT + shoulder / 2}" '
          f'{glass} {vis}/>'
          f'<geom type="cylinder" size="{NECK_RADIUS} {(MOUTH - BODY_HEIGHT - shoulder) / 2}" '
          f'pos="0 0 {(MOUTH + BODY_HEIGHT + shoulder) / 2}" {glass} {vis}/>'
          f'<geom type="cylinder" size="{0.8 * BODY_RADIUS} 0.04" pos="0 0 0.11" rgba="0.9 0.85 0.7 1" {vis}/>'
          f'{_cap_xml()}</body>')


def _retainer_xml() -> str:
  """The catch: a plate over the foot, a body of its own so that the task can move it out of the neck."""
  half_z = (RETAINER_BOTTOM - RETAINER_TOP) / 2
  return (f'<body name="bottle_retainer" pos="0.2 0 {TABLE_Z + MOUTH}">'
          f'<geom type="box" size="0.008 0.008 {half_z}" pos="0 0 {-RETAINER_TOP - half_z}" rgba="0 0 0 0" '
          f'group="3" {_RETAINER_CATCH}/></body>')


@struct.dataclass
class BottleState:
  mouth: jax.Array      # (3,) the mouth's centre
  unscrewed: jax.Array  # () bool: the cap has turned far enough; the retainer is gone


@register
class OpenWineBottle(Task):
  name = "open_wine_bottle"
  variation_count = 1
  max_steps = 4

  def objects(self):
    return SceneObjects(worldbody=_bottle_xml() + _retainer_xml(), graspables=(Graspable("cap", "cap_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._cap = scene.body_id("cap")
    self._turn_qpos = scene.joint_qpos("cap_turn")
    self._retainer = scene.body_id("bottle_retainer")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("open wine bottle", "screw open the wine bottle",
            "unscrew the bottle cap then remove it from the wine bottle")

  def sample(self, rng, variation, init):
    xy = jax.random.uniform(rng, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH))
    bottle = jnp.append(xy, TABLE_Z)
    mouth = bottle + jnp.array([0.0, 0.0, MOUTH])
    episode = place_body(place_body(init, self.scene.body_id("bottle"), bottle), self._retainer, mouth)
    return episode.replace(task=BottleState(mouth=mouth, unscrewed=jnp.bool_(False)))

  def evaluate(self, d, episode):
    s = episode.task
    offset = d.xpos[self._cap] - s.mouth
    in_mouth = (jnp.linalg.norm(offset[:2]) <= REGION_RADIUS) & (offset[2] >= 0.0) & (offset[2] <= REGION_HEIGHT)
    success = s.unscrewed & ~in_mouth
    unscrewed = s.unscrewed | (jnp.abs(d.qpos[self._turn_qpos]) >= UNSCREW_TURN)
    # The cap comes loose: the retainer leaves the neck before the next macro step.
    episode = place_body(episode, self._retainer, jnp.where(unscrewed, jnp.asarray(RETAINER_AWAY), s.mouth))
    return success, episode.replace(task=s.replace(unscrewed=unscrewed))

  def expert(self, episode):
    grasp = episode.task.mouth + jnp.array([0.0, 0.0, CAP_HALF_Z])   # the TCP at the cap's centre
    return pad_plan([
        action(grasp + jnp.array([0.0, 0.0, PREGRASP]), 1.0, GRASP_YAW), action(grasp, 0.0, GRASP_YAW),
        action(grasp, 0.0, GRASP_YAW - TWIST), action(grasp + jnp.array([0.0, 0.0, LIFT]), 0.0, GRASP_YAW - TWIST)],
        self.max_steps)
