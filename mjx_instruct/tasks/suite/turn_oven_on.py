"""turn_oven_on: turn the oven's left-most knob anti-clockwise (RLBench `turn_oven_on`).

A static oven (30 x 44 x 32 cm, drawn only; RLBench's is about 43 x 57 x 60 cm) facing the robot at
a random spot with a yaw of +-15 degrees (RLBench: +-45). Along the top of its front runs a control
strip tilted 45 degrees towards the robot, carrying six knobs 6 cm apart; the left-most (the robot's
left) is a 2.2 x 2.2 x 3 cm box on a damped hinge about the strip's normal, range 0-105 degrees
(RLBench: 0-90), positive anti-clockwise as seen from the front; the other five are drawn only. The
door (40 x 1.2 x 20 cm, 1.5 kg, with a window and a handle bar) hangs shut on a stiff hinge along its
bottom edge (see `open_oven`). Variations: 1. Success: the knob has turned
more than 1.5 rad (RLBench's test).

The expert approaches the knob along the strip's normal (pitched 45 degrees down, RLBench approaches
level), closes on it (the grasp attaches the knob, as RLBench attaches grasped parts), and rolls the
hand 95 degrees about its approach axis, which turns the knob with it (it grasps a quarter turn
back from the knob's marks, so the roll ends near joint 7's middle).
Differences from RLBench: the oven is scaled down and its controls tilted so that the knob is in the
arm's reach along its axis; RLBench's level approach at the front panel's height (49 cm) is outside it.
`open_oven` shares the oven.
"""

import dataclasses

import numpy as np

from mjx_instruct.sim.scene import TABLE_Z, Graspable
from mjx_instruct.tasks import fixtures, hinged
from mjx_instruct.tasks.base import action, pad_plan
from mjx_instruct.tasks.registry import register

OVEN_HALF = np.array([0.15, 0.22, 0.16])      # depth (x, into the oven), width (y), height (z)
STRIP_TILT = np.radians(45.0)                 # the control strip's normal, up from the horizontal
STRIP_CENTRE = np.array([-OVEN_HALF[0] + 0.02, 0.0, 2 * OVEN_HALF[2] - 0.02])  # on the front-top edge
STRIP_NORMAL = np.array([-np.cos(STRIP_TILT), 0.0, np.sin(STRIP_TILT)])       # towards the robot and up
KNOB_Y = (0.15, 0.09, 0.03, -0.03, -0.09, -0.15)  # left (+y) to right, as the robot sees them
KNOB_HALF = np.array([0.011, 0.011, 0.015])   # across, across, along the strip's normal
# The active knob's centre, oven frame: it stands out of the strip by its half length.
KNOB = STRIP_CENTRE + np.array([0.0, KNOB_Y[0], 0.0]) + (0.005 + KNOB_HALF[2]) * STRIP_NORMAL
RANGE = np.radians(105.0)
SUCCESS_ANGLE = 1.5
TURN = np.radians(95.0)
PREGRASP = 0.06
# The door: a panel on a hinge along y at the bottom of the oven's front; positive angles lower it towards the
# robot. Its handle bar runs along y near the top, 2.5 cm off the face.
DOOR_HALF = np.array([0.006, 0.2, 0.1])
DOOR_PIVOT = np.array([-OVEN_HALF[0] - DOOR_HALF[0], 0.0, 0.03])
DOOR_AXIS = np.array([0.0, -1.0, 0.0])
DOOR_MASS = 1.5
# A stiff hinge, as real oven doors have: it holds the door wherever gravity's torque (at most
# DOOR_MASS * g * DOOR_HALF[2], 1.47 N m) is smaller, i.e. below 24 degrees; further open, the door falls open.
DOOR_FRICTION = 0.6
HANDLE_STANDOFF = 0.025
HANDLE = np.array([-DOOR_HALF[0] - HANDLE_STANDOFF, 0.0, 2 * DOOR_HALF[2] - 0.02])  # door body frame


def oven_xml() -> str:
  """The oven (body `oven`, origin at its base centre, x into it), its left-most knob (body and hinge
  `oven_knob`, grasp site `oven_knob`) and its door (body and hinge `oven_door`, handle `oven_door_handle`)."""
  dx, dy, dz = OVEN_HALF
  steel, dark, glass, black = "0.78 0.79 0.82 1", "0.25 0.25 0.27 1", "0.12 0.14 0.18 1", "0.08 0.08 0.08 1"
  tilt = (0.0, -(np.pi / 2 - STRIP_TILT), 0.0)   # box z along the strip's normal
  knob_at = lambda y: STRIP_CENTRE + np.array([0.0, y, 0.0]) + (0.005 + KNOB_HALF[2]) * STRIP_NORMAL
  body = hinged.box_geom((dx, dy, dz - 0.03), (0.0, 0.0, dz - 0.03), steel)
  body += hinged.box_geom((0.03, dy, 0.006), STRIP_CENTRE, dark, euler=tilt)
  body += hinged.box_geom((0.001, dy - 0.04, 0.08), (-dx + 0.02, 0.0, 0.13), "0.35 0.12 0.05 1")  # the cavity's back
  body += "".join(hinged.box_geom(KNOB_HALF, knob_at(y), black, euler=tilt) for y in KNOB_Y[1:])
  knob = (hinged.box_geom(KNOB_HALF, (0.0, 0.0, 0.0), "0.85 0.1 0.1 1", "articulated", name="oven_knob", mass=0.05,
                          euler=tilt)
          + hinged.box_geom((0.002, 0.008, 0.0005), (KNOB_HALF[2] + 0.0005) * STRIP_NORMAL, "1 1 1 1",
                            euler=tilt))   # a pointer mark on the knob's face
  knob = hinged.hinged_body_xml("oven_knob", KNOB, STRIP_NORMAL, (0.0, RANGE), knob, damping=0.3,
                                extra=hinged.site_xml("oven_knob", (0.0, 0.0, 0.0)))
  door_centre = np.array([0.0, 0.0, DOOR_HALF[2]])
  door = (hinged.box_geom(DOOR_HALF, door_centre, steel, "articulated", name="oven_door_panel", mass=DOOR_MASS)
          + hinged.box_geom((0.001, DOOR_HALF[1] - 0.05, DOOR_HALF[2] - 0.04), door_centre - [DOOR_HALF[0], 0, 0.01],
                            glass)
          + hinged.handle_xml("oven_door", HANDLE, (0.006, DOOR_HALF[1] - 0.06, 0.006), (-HANDLE_STANDOFF, 0, 0),
                              rgba=black))
  door = hinged.hinged_body_xml("oven_door", DOOR_PIVOT, DOOR_AXIS, (0.0, np.pi / 2), door, damping=0.1,
                                frictionloss=DOOR_FRICTION)
  return f'<body name="oven" pos="0.45 0 {TABLE_Z}">{body}{knob}{door}</body>'


class Oven(hinged.HingedTask):
  """The oven facing the robot at a random spot, its door shut; shared with `open_oven`."""
  FIXTURE, PART = "oven", "oven_door"
  PIVOT, AXIS = DOOR_PIVOT, DOOR_AXIS
  GRASP = DOOR_PIVOT + HANDLE
  SPAWN_LOW, SPAWN_HIGH = (0.42, -0.04), (0.47, 0.04)
  MAX_YAW = np.radians(15.0)

  def fixture_xml(self):
    return oven_xml()

  def objects(self):
    door = super().objects()
    return dataclasses.replace(door, graspables=door.graspables + (Graspable("oven_knob", "oven_knob"),))

  def setup(self, scene):
    super().setup(scene)
    self._knob = scene.joint_qpos("oven_knob")


@register
class TurnOvenOn(Oven):
  name = "turn_oven_on"
  variation_count = 1
  max_steps = 4

  def instructions(self, variation):
    self.check_variation(variation)
    return ("turn on the oven", "grip the left most knob on the oven and rotate it anti-clockwise to turn the oven on",
            "turn the left most knob on the oven to switch the oven on", "heat up the oven", "get the oven hot",
            "preheat the oven", "get the oven heat going")

  def evaluate(self, d, episode):
    return d.qpos[self._knob] > SUCCESS_ANGLE, episode

  def expert(self, episode):
    return self.turn_knob(episode, TURN)

  def turn_knob(self, episode, turn):
    """Grasp the knob along its axis and roll the hand by `turn` (rad, anti-clockwise seen from the front)."""
    knob, normal = self.to_world(episode, KNOB), self.fixture_dir(episode, STRIP_NORMAL)
    across = self.fixture_dir(episode, [0.0, 1.0, 0.0])
    # The square knob fits the fingers every quarter turn: grasping a quarter turn back keeps joint 7 off its limit.
    quat, rolled = (fixtures.axial_quat(normal, across, roll) for roll in (-np.pi / 2, turn - np.pi / 2))
    return pad_plan([action(knob + PREGRASP * normal, 1.0, quat=quat), action(knob, 0.0, quat=quat),
                     action(knob, 0.0, quat=rolled)], self.max_steps)
