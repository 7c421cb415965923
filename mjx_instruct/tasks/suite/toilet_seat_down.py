"""toilet_seat_down: put the raised toilet seat down (RLBench `toilet_seat_down`).

The toilet of `toilet_seat_up` (same bowl, tank, seat, placement and yaw of +-15 degrees); the seat
starts up at its 100-degree stop, leaning back against it. Variations: 1. The expert closes its hand
above and behind the seat's top edge, comes down behind it (over the tank), pushes it forward past
upright (then it falls) and follows it down to the bowl in two macro steps round the hinge; nothing
is grasped (RLBench's closed-fist push). Success: the seat turned more than 1.7 rad towards the bowl
(RLBench's test: within 2.6 degrees of flat).
"""

import numpy as np

from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import toilet_seat_up

LOWERED_BY = 1.7
PUSH_RADIUS = 0.2
ARC = np.radians([50.0, -1.0])


@register
class ToiletSeatDown(toilet_seat_up.Toilet):
  name = "toilet_seat_down"
  variation_count = 1
  max_steps = 4
  START_ANGLE = toilet_seat_up.RANGE
  GRASPED = False

  def instructions(self, variation):
    self.check_variation(variation)
    return ("toilet seat down", "put the toilet seat down", "grasping the top of the lid, close the toilet seat",
            "put the toilet lid down", "leave the toilet seat down", "close the lid on the toilet",
            "lower the toilet seat", "grip the edge of the toilet lid and lower it flat on the toilet seat")

  def evaluate(self, d, episode):
    return self.START_ANGLE - self.angle(d) > LOWERED_BY, episode

  def expert(self, episode):
    return self.press_plan(episode, PUSH_RADIUS, ARC)
