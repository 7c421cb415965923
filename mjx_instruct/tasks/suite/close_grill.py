"""close_grill: lower the open barbecue lid shut by its handle (RLBench `close_grill`).

The grill of `open_grill` (same body, lid, handle, placement and yaw of +-20 degrees; RLBench: +-90);
the lid starts open at its 60-degree stop and stays there (hinge friction). Variations: 1. The
expert grasps the handle bar near its left end from the side, fingers closing across the bar
(RLBench comes down on it from above), carries the lid down round the hinge in three macro steps,
pressing it onto its stop, and opens the hand (RLBench: a 7-point arc, then [O]; the episode ends
as soon as the lid is shut, so the release only runs after a lid left open). Success: the lid turned
more than 50 degrees towards shut, i.e. it is within 10 degrees of shut (RLBench's test).
"""

import numpy as np

from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import open_grill

CLOSED_BY = np.radians(50.0)
ARC = np.radians([40.0, 20.0, -1.0])


@register
class CloseGrill(open_grill.Grill):
  name = "close_grill"
  variation_count = 1
  max_steps = 6
  START_ANGLE = open_grill.RANGE

  def instructions(self, variation):
    self.check_variation(variation)
    return ("close the grill", "grasp the handle and lower the grill cover to close it", "close the bbq",
            "close the barbecue")

  def evaluate(self, d, episode):
    return self.START_ANGLE - self.angle(d) > CLOSED_BY, episode

  def expert(self, episode):
    return self.lower_plan(episode, ARC)

  def lower_plan(self, episode, arc):
    """Grasp the handle, carry the lid down through the lid angles `arc` (rad), then let go (RLBench opens the
    hand at the end of its arc)."""
    return self.lift_plan(episode, arc).at[2 + len(arc):, -1].set(1.0)
