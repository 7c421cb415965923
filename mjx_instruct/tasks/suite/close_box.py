"""close_box: swing the open box lid shut (RLBench `close_box`).

The box of `open_box` (same box and lid, yaw of +-15 degrees, spawned 6 cm nearer the robot so the
thrown-back lid stays in reach); the lid starts 150 degrees open, lying back at RLBench's start pose
(2.365 rad in its frame), against its stop. Variations: 1. The expert grasps the lid's left side edge 12 cm from the
hinge, approaching sideways with the fingers closing across the lid (RLBench pushes it over with a
closed hand from behind, out of reach here for a lid lying back), and three macro steps carry it
round the hinge and press it shut. Success: the lid turned more than 2.6 rad towards shut (RLBench's
test: within 1 degree of shut).
"""

import numpy as np

from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import open_box

START = np.radians(150.0)
CLOSED_BY = 2.6
ARC = np.radians([100.0, 50.0, -1.0])
GRASP_RADIUS = 0.12   # from the hinge: nearer, the thrown-back lid's edge is in reach from the side
PREGRASP = 0.06


@register
class CloseBox(open_box.Box):
  name = "close_box"
  variation_count = 1
  max_steps = 5
  START_ANGLE = START
  GRASP = open_box.LID_PIVOT + np.array([-GRASP_RADIUS, open_box.LID_HALF[1] - 0.012, 0.0])
  SPAWN_LOW, SPAWN_HIGH = (0.08, -0.1), (0.16, 0.02)

  def instructions(self, variation):
    self.check_variation(variation)
    return ("close box", "close the lid on the box", "shut the box", "shut the box lid")

  def evaluate(self, d, episode):
    return self.START_ANGLE - self.angle(d) > CLOSED_BY, episode

  def expert(self, episode):
    return self.lift_plan(episode, ARC, PREGRASP)
