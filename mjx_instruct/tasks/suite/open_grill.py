"""open_grill: lift the barbecue's lid open by its handle (RLBench `open_grill`).

A static barbecue grill (drawn only) facing the robot with a random spot (x 0.2-0.3 m, |y| < 0.1 m)
and a yaw of +-20 degrees (RLBench: +-90): a black firebox (19 x 29 x 12 cm) on four 10 cm legs with
a lower shelf, and a wooden side shelf on its right (RLBench's body is 30 x 55 x 30 cm; ours is 19 cm
deep and 44 cm wide with the shelf, 30 cm tall with the lid shut). The lid (a 19 x 29 x 8 cm red
hood with a raised top, RLBench 19 x 29 x 9 cm; 0.8 kg, RLBench 5.3 kg) hangs on a hinge along the grill's y at its
back top edge, range 0-60 degrees (positive lifts the front edge up and back), and carries a handle
bar (18 x 1.6 x 1.6 cm) 4 cm in front of its face. The hinge has 1.2 N m of friction, more than the
lid's weight pulls (0.86 N m at most), so the lid stays wherever the hand leaves it.
Variations: 1. The expert grasps the handle bar near its left end from the side (RLBench grasps it
head-on; turning a head-on or top-down grasp 60 degrees over the hinge swings the wrist from folded
to outstretched, while a sideways grasp only rolls the hand), its fingers closing across the bar;
closing attaches the lid (weld), and three macro steps carry it round the hinge to 58 degrees
(RLBench: a 5-point arc). Success: the lid turned more than 50 degrees (RLBench's test).
"""

import numpy as np

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.registry import register

LEG_HEIGHT = 0.1
FIREBOX_HALF = np.array([0.095, 0.145, 0.06])   # depth (x, away from the robot), width (y), height (z)
FIREBOX_TOP = LEG_HEIGHT + 2 * FIREBOX_HALF[2]
LID_HALF = np.array([0.095, 0.145, 0.04])
LID_PIVOT = np.array([FIREBOX_HALF[0], 0.0, FIREBOX_TOP + LID_HALF[2]])   # back edge, in the lid's mid-plane
RANGE = np.radians(60.0)
LID_MASS = 0.8
LID_FRICTION = 1.2           # N m: holds the lid wherever the hand leaves it (its weight pulls with <= 0.86 N m)
HANDLE_STANDOFF = 0.04
HANDLE_HALF = np.array([0.008, 0.09, 0.008])
HANDLE_POSTS_Y = 0.05        # the drawn posts stand nearer the middle, leaving the bar's ends free for the fingers
# Handle bar centre in the lid body's frame (origin on the hinge line), lid shut.
HANDLE = np.array([-2 * LID_HALF[0] - HANDLE_STANDOFF, 0.0, 0.0])
# Grasp point near the bar's left (+y) end; the fingertips stop short of the posts.
GRASP = LID_PIVOT + HANDLE + np.array([0.0, HANDLE_HALF[1] - 0.015, 0.0])
OPENED = np.radians(50.0)
ARC = np.radians([20.0, 40.0, 58.0])


def handle_xml() -> str:
  """The handle bar across the lid's front (articulated collision, geom `grill_lid_handle`) on two drawn posts,
  and the grasp site `grill_lid_handle` near its left end."""
  steel = "0.7 0.7 0.72 1"
  posts = "".join(hinged.box_geom((HANDLE_STANDOFF / 2, 0.005, 0.005), HANDLE + [HANDLE_STANDOFF / 2, y, 0], steel)
                  for y in (-HANDLE_POSTS_Y, HANDLE_POSTS_Y))
  return (hinged.box_geom(HANDLE_HALF, HANDLE, steel, "articulated", name="grill_lid_handle", mass=0.05) + posts
          + hinged.site_xml("grill_lid_handle", GRASP - LID_PIVOT))


def grill_xml() -> str:
  """The grill (body `grill`, origin at its base centre, x away from the robot) and its lid (body and hinge
  `grill_lid`, handle geom and site `grill_lid_handle`)."""
  black, red, steel, wood = "0.1 0.1 0.11 1", "0.55 0.08 0.06 1", "0.6 0.6 0.62 1", "0.55 0.38 0.22 1"
  dx, dy, dz = FIREBOX_HALF
  leg = (0.012, 0.012, LEG_HEIGHT / 2 + 0.01)
  body = "".join(hinged.box_geom(leg, (sx * (dx - 0.015), sy * (dy - 0.015), LEG_HEIGHT / 2), steel)
                 for sx in (-1, 1) for sy in (-1, 1))
  body += hinged.box_geom((dx - 0.01, dy - 0.01, 0.004), (0, 0, 0.035), steel)                     # lower shelf
  body += hinged.box_geom(FIREBOX_HALF, (0, 0, LEG_HEIGHT + dz), black)
  body += hinged.box_geom((0.07, 0.075, 0.006), (0, -dy - 0.075, FIREBOX_TOP - 0.03), wood)        # side shelf
  body += hinged.box_geom((0.006, 0.006, 0.045), (0, -dy - 0.14, FIREBOX_TOP - 0.075), steel)      # shelf strut
  lid_center = np.array([-LID_HALF[0], 0.0, 0.0])
  lid = (hinged.box_geom(LID_HALF, lid_center, red, "articulated", name="grill_lid_panel", mass=LID_MASS)
         + hinged.box_geom(LID_HALF * [0.8, 0.9, 0.3], lid_center + [0, 0, LID_HALF[2] * 1.25], red)     # domed top
         + hinged.box_geom((0.002, 0.03, 0.012), lid_center - [LID_HALF[0], 0, -0.015], steel)          # thermometer
         + handle_xml())
  lid = hinged.hinged_body_xml("grill_lid", LID_PIVOT, hinged.LidTask.AXIS, (0.0, RANGE), lid,
                               frictionloss=LID_FRICTION)
  return f'<body name="grill" pos="0.25 0 {TABLE_Z}">{body}{lid}</body>'


class Grill(hinged.LidTask):
  """The grill facing the robot. Its experts grasp the handle's left end from the side (`lift_plan`)."""
  FIXTURE, PART = "grill", "grill_lid"
  PIVOT = LID_PIVOT
  GRASP = GRASP
  LID_HALF_THICK = LID_HALF[2]
  SPAWN_LOW, SPAWN_HIGH = (0.2, -0.1), (0.3, 0.1)
  MAX_YAW = np.radians(20.0)

  def fixture_xml(self):
    return grill_xml()


@register
class OpenGrill(Grill):
  name = "open_grill"
  variation_count = 1
  max_steps = 5

  def instructions(self, variation):
    self.check_variation(variation)
    return ("open the grill", "grasp tha handle and raise the cover up to open the grill", "open the bbq",
            "open the barbecue")

  def evaluate(self, d, episode):
    return self.angle(d) > OPENED, episode

  def expert(self, episode):
    return self.lift_plan(episode, ARC)
