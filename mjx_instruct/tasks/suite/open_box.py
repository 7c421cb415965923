"""open_box: swing the box's lid open (RLBench `open_box`).

A static open-top box (25 x 35 x 15 cm, 1 cm walls, drawn only) facing the robot with a random spot
and a yaw of +-15 degrees (RLBench: +-22.5). Its lid (27 x 35 x 1 cm, 0.94 kg) hangs on a hinge along
the box's back top edge, range 0-150 degrees (RLBench: -14.5 to 150, closed at -14.5; ours stops where
close_box starts, so a thrown-back lid rests there), and starts shut. Variations: 1. The expert grasps the lid's left side edge 4 cm behind its front, approaching
sideways with the fingers closing across the lid's thickness (RLBench grasps the front edge head-on;
turning that grasp over the hinge sends the wrist through its limits, while a sideways grasp only
rolls the hand); closing attaches the lid (weld), and three macro steps carry it round the hinge to
105 degrees (RLBench: an 11-point arc up and over). Success: the lid turned more than pi/2 (RLBench's
test).
"""

import numpy as np

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.registry import register

BOX_HALF = np.array([0.125, 0.175, 0.075])
LID_HALF = np.array([0.135, 0.175, 0.005])
LID_PIVOT = np.array([BOX_HALF[0], 0.0, 2 * BOX_HALF[2] + LID_HALF[2]])
RANGE = np.radians(150.0)   # the lid rests there when thrown back (close_box starts there)
# Grasp point on the lid's left (+y) side edge, 4 cm behind its front, with the lid shut.
GRASP = LID_PIVOT + np.array([-2 * LID_HALF[0] + 0.04, LID_HALF[1] - 0.012, 0.0])
OPENED = np.pi / 2
ARC = np.radians([35.0, 70.0, 105.0])


def box_xml(grasp) -> str:
  """The box (body `box`, origin at its base centre, x away from the robot) and its lid (body and hinge
  `box_lid`, grasp site `box_lid_handle` at `grasp`, box frame, lid shut)."""
  dx, dy, dz = BOX_HALF
  t = 0.005
  brown, inside = "0.6 0.42 0.25 1", "0.45 0.3 0.18 1"
  walls = [((dx, dy, t), (0, 0, t)), ((t, dy, dz), (dx - t, 0, dz)), ((t, dy, dz), (-dx + t, 0, dz)),
           ((dx, t, dz), (0, dy - t, dz)), ((dx, t, dz), (0, -dy + t, dz))]
  body = "".join(hinged.box_geom(h, p, brown if k else inside) for k, (h, p) in enumerate(walls))
  lid_center = np.array([-LID_HALF[0], 0.0, 0.0])
  lid = (hinged.box_geom(LID_HALF, lid_center, "0.7 0.5 0.3 1", "articulated", name="box_lid_panel", mass=0.94)
         + hinged.box_geom((0.006, 0.03, 0.006), (-2 * LID_HALF[0] - 0.004, 0, 0), "0.3 0.2 0.1 1"))   # drawn lip
  lid = hinged.hinged_body_xml("box_lid", LID_PIVOT, hinged.LidTask.AXIS, (0.0, RANGE), lid, damping=0.2,
                               extra=hinged.site_xml("box_lid_handle", np.asarray(grasp) - LID_PIVOT))
  return f'<body name="box" pos="0.2 0 {TABLE_Z}">{body}{lid}</body>'


class Box(hinged.LidTask):
  FIXTURE, PART = "box", "box_lid"
  PIVOT = LID_PIVOT
  GRASP = GRASP
  LID_HALF_THICK = LID_HALF[2]
  SPAWN_LOW, SPAWN_HIGH = (0.14, -0.1), (0.22, 0.02)
  MAX_YAW = np.radians(15.0)

  def fixture_xml(self):
    return box_xml(self.GRASP)


@register
class OpenBox(Box):
  name = "open_box"
  variation_count = 1
  max_steps = 5

  def instructions(self, variation):
    self.check_variation(variation)
    return ("open box", "open the box lid", "open the box", "grasp the lid and open the box")

  def evaluate(self, d, episode):
    return self.angle(d) > OPENED, episode

  def expert(self, episode):
    return self.lift_plan(episode, ARC)
