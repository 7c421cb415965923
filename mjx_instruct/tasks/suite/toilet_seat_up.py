"""toilet_seat_up: lift the toilet seat up (RLBench `toilet_seat_up`).

A static toilet (32 x 26 x 18 cm bowl and a 10 x 30 x 20 cm tank behind it, drawn only) facing the
robot with a random spot and a yaw of +-15 degrees (RLBench: +-45). The seat (25 x 22 x 1.2 cm,
0.18 kg) hangs on a hinge along the bowl's back edge, range 0-100 degrees, and starts down (0).
Variations: 1. The expert grasps the seat's left side edge 4 cm behind its front, approaching
sideways with the fingers closing across the seat's thickness (RLBench grasps the front edge head-on;
turning that grasp over the hinge sends the wrist through its limits, while a sideways grasp only
rolls the hand); closing attaches the seat (weld), and three macro steps carry it round the hinge to
90 degrees (RLBench: a 10-point arc). Success: the seat turned more than 1.40 rad (RLBench's test).
"""

import numpy as np

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.registry import register

BOWL_HALF = np.array([0.16, 0.13, 0.09])
SEAT_HALF = np.array([0.125, 0.11, 0.006])
SEAT_PIVOT = np.array([0.12, 0.0, 2 * BOWL_HALF[2] + 0.01 + SEAT_HALF[2]])
RANGE = np.radians(100.0)
# Grasp point on the seat's left (+y) side edge, 4 cm behind its front, with the seat down.
GRASP = SEAT_PIVOT + np.array([-2 * SEAT_HALF[0] + 0.04, SEAT_HALF[1] - 0.012, 0.0])
LIFTED = 1.40
ARC = np.radians([30.0, 60.0, 90.0])


def toilet_xml() -> str:
  """The toilet (body `toilet`, origin at the bowl's base centre, x away from the robot) and its seat
  (body and hinge `toilet_seat`, grasp site `toilet_seat_handle`)."""
  white, water = "0.95 0.95 0.97 1", "0.55 0.7 0.85 1"
  body = hinged.box_geom(BOWL_HALF, (0, 0, BOWL_HALF[2]), white)
  body += hinged.box_geom((0.12, 0.09, 0.002), (-0.01, 0, 2 * BOWL_HALF[2] + 0.001), water)
  body += hinged.box_geom((0.14, 0.115, 0.005), (-0.01, 0, 2 * BOWL_HALF[2] + 0.005), "0.9 0.9 0.9 1")  # rim
  body += hinged.box_geom((0.05, 0.15, 0.1), (SEAT_PIVOT[0] + 0.07, 0, 0.2), white)                 # tank
  seat_center = np.array([-SEAT_HALF[0], 0.0, 0.0])
  seat = hinged.box_geom(SEAT_HALF, seat_center, "0.85 0.85 0.88 1", "articulated", name="toilet_seat_panel",
                         mass=0.18)
  seat = hinged.hinged_body_xml("toilet_seat", SEAT_PIVOT, hinged.LidTask.AXIS, (0.0, RANGE), seat, damping=0.05,
                                extra=hinged.site_xml("toilet_seat_handle", GRASP - SEAT_PIVOT))
  return f'<body name="toilet" pos="0.2 0 {TABLE_Z}">{body}{seat}</body>'


class Toilet(hinged.LidTask):
  FIXTURE, PART = "toilet", "toilet_seat"
  PIVOT = SEAT_PIVOT
  GRASP = GRASP
  LID_HALF_THICK = SEAT_HALF[2]
  SPAWN_LOW, SPAWN_HIGH = (0.12, -0.08), (0.2, 0.08)
  MAX_YAW = np.radians(15.0)

  def fixture_xml(self):
    return toilet_xml()


@register
class ToiletSeatUp(Toilet):
  name = "toilet_seat_up"
  variation_count = 1
  max_steps = 5

  def instructions(self, variation):
    self.check_variation(variation)
    return ("lift toilet seat up", "put the toilet seat up", "leave the lid of the toilet seat in a upright position",
            "grip the edge of the toilet seat and lift it up to an upright position", "leave the toilet lid open",
            "raise the toilet seat")

  def evaluate(self, d, episode):
    return self.angle(d) > LIFTED, episode

  def expert(self, episode):
    return self.lift_plan(episode, ARC)
