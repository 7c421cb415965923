"""open_microwave: pull the microwave door open (RLBench `open_microwave`).

A static microwave (42 x 28 x 26 cm shell, drawn only; RLBench's is 57 x 28 x 31 cm) facing the
robot with a random spot and a yaw of +-15 degrees (RLBench: +-22.5). Its door (31 x 1.4 x 25 cm,
1.8 kg) hangs on a vertical hinge at the shell's left front edge (as the robot sees it), range 0-90
degrees, and carries a vertical handle bar (1.6 x 1.6 x 12 cm) 5 cm off its face near the free
edge. Variations: 1. The expert comes down on the top of the handle, fingers pointing down and
straddling the bar (RLBench approaches level); closing attaches the door (weld), and three macro
steps carry the hand around the hinge to 88 degrees (RLBench: a 10-point arc to about 90).
Success: the door turned more than 80 degrees (RLBench's test).
The shell is scaled down (door 31 cm wide, RLBench 46 cm) and spawned 0.44-0.49 m out: a wider door
swings its handle into the arm's base.
"""

import numpy as np

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.registry import register

SHELL_HALF = np.array([0.14, 0.21, 0.13])   # depth (x, into the microwave), width (y), height (z)
DOOR_HALF = np.array([0.007, 0.155, 0.125])
DOOR_PIVOT = np.array([-SHELL_HALF[0] - DOOR_HALF[0], SHELL_HALF[1], 0.0])  # left front edge, at the table
DOOR_AXIS = np.array([0.0, 0.0, -1.0])      # positive angles swing the free edge towards the robot
HANDLE_STANDOFF = 0.05
HANDLE_HALF = np.array([0.008, 0.008, 0.06])
# Handle centre in the door body's frame (origin on the hinge line, at the table), and the grasp point
# near its top: the hand comes down on the bar from above, fingers straddling it.
HANDLE = np.array([-DOOR_HALF[0] - HANDLE_STANDOFF, -2 * DOOR_HALF[1] + 0.03, 0.17])
GRASP = HANDLE + np.array([0.0, 0.0, 0.04])
OPENED = np.radians(80.0)
ARC = np.radians([30.0, 60.0, 88.0])


def microwave_xml() -> str:
  """The microwave (body `microwave`, origin at its base centre, x into it) and its door (body and hinge
  `microwave_door`, handle geom and site `microwave_door_handle`)."""
  dx, dy, dz = SHELL_HALF
  t = 0.01
  white, dark = "0.9 0.9 0.88 1", "0.12 0.12 0.14 1"
  shell = "".join(hinged.box_geom(h, p, white) for h, p in [
      ((dx, dy, t), (0, 0, 2 * dz - t)), ((dx, dy, t), (0, 0, t)), ((t, dy, dz), (dx - t, 0, dz)),
      ((dx, t, dz), (0, dy - t, dz)), ((dx, t, dz), (0, -dy + t, dz))])
  panel_y = -dy + (2 * dy - 2 * DOOR_HALF[1]) / 2   # control panel right of the door
  shell += hinged.box_geom((0.004, dy - DOOR_HALF[1], dz - t), (-dx + 0.004, panel_y, dz), "0.3 0.3 0.32 1")
  shell += hinged.box_geom((dx - 2 * t, DOOR_HALF[1] - t, 0.003), (0, dy - DOOR_HALF[1], 0.06),
                           "0.8 0.8 0.8 1")   # turntable floor, seen through the open door
  door_center = np.array([0.0, -DOOR_HALF[1], dz])
  door = (hinged.box_geom(DOOR_HALF, door_center, white, "articulated", name="microwave_door_panel", mass=1.8)
          + hinged.box_geom((0.002, DOOR_HALF[1] * 0.7, DOOR_HALF[2] * 0.7), door_center - [DOOR_HALF[0], 0.02, 0],
                            dark)
          + hinged.handle_xml("microwave_door", HANDLE, HANDLE_HALF, (-HANDLE_STANDOFF, 0, 0), GRASP))
  door = hinged.hinged_body_xml("microwave_door", DOOR_PIVOT, DOOR_AXIS, (0.0, np.radians(90.0)), door, damping=0.5)
  return f'<body name="microwave" pos="0.45 0 {TABLE_Z}">{shell}{door}</body>'


class Microwave(hinged.SideDoorTask):
  FIXTURE, PART = "microwave", "microwave_door"
  PIVOT, AXIS = DOOR_PIVOT, DOOR_AXIS
  GRASP = DOOR_PIVOT + GRASP
  # Fingers close along the door: the swing then runs joint 7 from its far end towards its middle.
  CLOSING = np.array([0.0, 1.0, 0.0])
  SPAWN_LOW, SPAWN_HIGH = (0.44, -0.06), (0.49, 0.06)
  MAX_YAW = np.radians(15.0)

  def fixture_xml(self):
    return microwave_xml()


@register
class OpenMicrowave(Microwave):
  name = "open_microwave"
  variation_count = 1
  max_steps = 5

  def instructions(self, variation):
    self.check_variation(variation)
    return ("open microwave", "open the microwave door", "pull the microwave door open")

  def evaluate(self, d, episode):
    return self.angle(d) > OPENED, episode

  def expert(self, episode):
    return self.pull_plan(episode, ARC)
