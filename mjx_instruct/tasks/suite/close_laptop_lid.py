"""close_laptop_lid: fold the open laptop's lid shut (RLBench `close_laptop_lid`).

A laptop (35 x 25 x 1.5 cm base with a drawn keyboard) on a 40 x 30 x 10 cm holder, both static and
drawn only (RLBench: free bodies of 1.35 and 12 kg), facing the robot with a random spot and a yaw
of +-15 degrees. The lid (34 x 24.5 x 0.6 cm, 0.3 kg, drawn screen) hangs on a hinge along the
base's back edge, range 0-105 degrees, and starts open at 105 (leaning back 15 degrees, as in
RLBench, where 0 is that open pose). Variations: 1. The expert closes its hand above and behind the
lid's top edge, comes down behind it, pushes it forward past upright (then it falls) and follows it
down, pressing it flat, in two macro steps round the hinge (RLBench: an 11-point arc). Nothing is
grasped. Success: the lid turned more than 1.79 rad towards shut (RLBench's test: within 2.4
degrees of flat).
"""

import numpy as np

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.registry import register

HOLDER_HALF = np.array([0.15, 0.2, 0.05])
BASE_HALF = np.array([0.125, 0.175, 0.0075])
BASE_TOP = 2 * HOLDER_HALF[2] + 2 * BASE_HALF[2]
LID_HALF = np.array([0.1225, 0.17, 0.003])
LID_PIVOT = np.array([BASE_HALF[0], 0.0, BASE_TOP + LID_HALF[2]])
OPEN = np.radians(105.0)
CLOSED_BY = 1.79
PUSH_RADIUS = 0.2
ARC = np.radians([50.0, -1.0])


def laptop_xml() -> str:
  """The laptop on its holder (body `laptop`, origin at the holder's base centre, x away from the robot)
  and its lid (body and hinge `laptop_lid`)."""
  grey, dark, black = "0.6 0.62 0.65 1", "0.25 0.25 0.28 1", "0.05 0.05 0.08 1"
  body = hinged.box_geom(HOLDER_HALF, (0, 0, HOLDER_HALF[2]), "0.35 0.3 0.25 1")
  body += hinged.box_geom(BASE_HALF, (0, 0, 2 * HOLDER_HALF[2] + BASE_HALF[2]), grey)
  body += hinged.box_geom((0.06, 0.15, 0.001), (0.03, 0, BASE_TOP + 0.001), dark)   # keyboard
  lid_center = np.array([-LID_HALF[0], 0.0, 0.0])
  lid = (hinged.box_geom(LID_HALF, lid_center, grey, "articulated", name="laptop_lid_panel", mass=0.3)
         + hinged.box_geom((LID_HALF[0] - 0.012, LID_HALF[1] - 0.012, 0.001), lid_center - [0, 0, LID_HALF[2]], black))
  lid = hinged.hinged_body_xml("laptop_lid", LID_PIVOT, hinged.LidTask.AXIS, (0.0, OPEN), lid, damping=0.05)
  return f'<body name="laptop" pos="0.2 0 {TABLE_Z}">{body}{lid}</body>'


@register
class CloseLaptopLid(hinged.LidTask):
  name = "close_laptop_lid"
  variation_count = 1
  max_steps = 4
  FIXTURE, PART = "laptop", "laptop_lid"
  PIVOT = LID_PIVOT
  GRASP = LID_PIVOT
  LID_HALF_THICK = LID_HALF[2]
  SPAWN_LOW, SPAWN_HIGH = (0.12, -0.08), (0.2, 0.08)
  MAX_YAW = np.radians(15.0)
  START_ANGLE = OPEN
  GRASPED = False

  def fixture_xml(self):
    return laptop_xml()

  def instructions(self, variation):
    self.check_variation(variation)
    return ("close laptop lid", "close the laptop", "shut the laptop lid")

  def evaluate(self, d, episode):
    return self.START_ANGLE - self.angle(d) > CLOSED_BY, episode

  def expert(self, episode):
    return self.press_plan(episode, PUSH_RADIUS, ARC)
