"""open_fridge: pull the fridge's top door open (RLBench `open_fridge`).

A static fridge (30 x 32 x 96 cm shell with three shelves, drawn only; RLBench's is 25 x 35 x 96 cm)
facing the robot with a random spot and a yaw of +-15 degrees (RLBench: +-45). Its top door (32 x
2.9 x 54.5 cm, 2 kg, from 41 cm up) hangs on a vertical hinge at the shell's right front edge (as the
robot sees it), range 0-90 degrees, with a vertical handle bar (1.6 x 1.6 x 16 cm) 5 cm off its face
near the free edge; the bottom door is drawn shut. Variations: 1. The expert comes down on the top
of the handle (60 cm up), fingers pointing down and straddling the bar (RLBench approaches level);
closing attaches the door (weld), and three macro steps carry the hand round the hinge to 82
degrees (RLBench: a 9-point arc). Success: the top door turned more than 70 degrees (RLBench's test).
The door is 32 cm wide (RLBench 34) and the fridge spawns 0.44-0.49 m out, so the swinging handle
stays clear of the arm's base.
"""

import numpy as np

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.registry import register

SHELL_HALF = np.array([0.15, 0.16, 0.48])    # depth (x, into the fridge), width (y), height (z)
DOOR_HALF = np.array([0.0145, 0.16, 0.2725])
DOOR_BOTTOM = 0.41
DOOR_PIVOT = np.array([-SHELL_HALF[0] - DOOR_HALF[0], -SHELL_HALF[1], 0.0])  # right front edge, at the table
DOOR_AXIS = np.array([0.0, 0.0, 1.0])        # positive angles swing the free edge towards the robot
HANDLE_STANDOFF = 0.05
HANDLE_HALF = np.array([0.008, 0.008, 0.08])
# Handle centre in the door body's frame (origin on the hinge line, at the table), and the grasp point
# near its top.
HANDLE = np.array([-DOOR_HALF[0] - HANDLE_STANDOFF, 2 * DOOR_HALF[1] - 0.03, 0.5])
GRASP = HANDLE + np.array([0.0, 0.0, 0.05])
OPENED = np.radians(70.0)
ARC = np.radians([28.0, 55.0, 82.0])
PREGRASP = 0.05   # the hand waits this far above the handle: higher is at the edge of the arm's reach


def fridge_xml() -> str:
  """The fridge (body `fridge`, origin at its base centre, x into it) and its top door (body and hinge
  `fridge_door`, handle geom and site `fridge_door_handle`)."""
  dx, dy, dz = SHELL_HALF
  t = 0.012
  white, grey, dark = "0.93 0.93 0.95 1", "0.75 0.77 0.8 1", "0.2 0.2 0.22 1"
  shell = "".join(hinged.box_geom(h, p, white) for h, p in [
      ((dx, dy, t), (0, 0, 2 * dz - t)), ((dx, dy, t), (0, 0, t)), ((t, dy, dz), (dx - t, 0, dz)),
      ((dx, t, dz), (0, dy - t, dz)), ((dx, t, dz), (0, -dy + t, dz))])
  shell += "".join(hinged.box_geom((dx - 2 * t, dy - 2 * t, 0.004), (0, 0, h), grey) for h in (0.45, 0.62, 0.79))
  bottom = DOOR_BOTTOM - 0.03
  shell += hinged.box_geom((DOOR_HALF[0], dy, bottom / 2 - 0.01), (-dx - DOOR_HALF[0], 0, bottom / 2 + 0.01), white)
  shell += hinged.box_geom((0.01, 0.008, 0.06), (-dx - 2 * DOOR_HALF[0] - 0.01, dy - 0.03, bottom - 0.1), dark)
  door_center = np.array([0.0, DOOR_HALF[1], DOOR_BOTTOM + DOOR_HALF[2]])
  door = (hinged.box_geom(DOOR_HALF, door_center, white, "articulated", name="fridge_door_panel", mass=2.0)
          + hinged.handle_xml("fridge_door", HANDLE, HANDLE_HALF, (-HANDLE_STANDOFF, 0, 0), GRASP, dark))
  door = hinged.hinged_body_xml("fridge_door", DOOR_PIVOT, DOOR_AXIS, (0.0, np.radians(90.0)), door, damping=0.5)
  return f'<body name="fridge" pos="0.45 0 {TABLE_Z}">{shell}{door}</body>'


class Fridge(hinged.SideDoorTask):
  FIXTURE, PART = "fridge", "fridge_door"
  PIVOT, AXIS = DOOR_PIVOT, DOOR_AXIS
  GRASP = DOOR_PIVOT + GRASP
  # The mirror image of the microwave's grasp: the swing runs joint 7 from its far end towards its middle.
  CLOSING = np.array([0.0, -1.0, 0.0])
  SPAWN_LOW, SPAWN_HIGH = (0.44, -0.06), (0.49, 0.06)
  MAX_YAW = np.radians(15.0)

  def fixture_xml(self):
    return fridge_xml()


@register
class OpenFridge(Fridge):
  name = "open_fridge"
  variation_count = 1
  max_steps = 5

  def instructions(self, variation):
    self.check_variation(variation)
    return ("open fridge", "grip the handle and slide the fridge door open", "open the fridge door")

  def evaluate(self, d, episode):
    return self.angle(d) > OPENED, episode

  def expert(self, episode):
    return self.pull_plan(episode, ARC, PREGRASP)
