"""close_fridge: push the fridge's open top door shut (RLBench `close_fridge`).

The fridge of `open_fridge` (same shell and doors), spawned 12-18 cm to the robot's right and
turned 0-20 degrees to its left from facing it, so that the open door clears the hand's start pose
by a palm's width (RLBench: yaw +-45); the top door starts 40 degrees open, as in RLBench. Variations: 1. The expert closes its hand beside the open door,
passes round the door's free edge (the arm starts on its inner side and cannot reach over it), meets
the door's outer face 60 cm up, fingers pointing down and the palm's thin side against the face, and
sweeps it shut in two macro steps round the hinge; nothing is grasped. Success: the top door is within 10 degrees of shut (RLBench: it moved more than 30
degrees, from 40).
"""

import numpy as np

from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import open_fridge as fridge

CLOSED = np.radians(10.0)
PUSH_RADIUS = 0.22         # contact point from the hinge, along the door
PUSH_HEIGHT = 0.6
ROUND_EDGE = 0.46          # the hand passes the free edge this far from the hinge, along the door,
ROUND_DEPTHS = (0.16, -0.04)  # first this far behind the touching pose (inner side), then in front of it
PALM_HALF_THICK = 0.025    # the palm (above the pads) meets the tall door first
PRESS = 0.003              # it sinks this far into the face, so the push reaches the stop
# The TCP touching the shut door's outer face, appliance frame.
TOUCH = fridge.DOOR_PIVOT + np.array([-fridge.DOOR_HALF[0] - PALM_HALF_THICK + PRESS, PUSH_RADIUS, PUSH_HEIGHT])


@register
class CloseFridge(hinged.PushedShutDoor, fridge.Fridge):
  name = "close_fridge"
  variation_count = 1
  max_steps = 5
  START_ANGLE = np.radians(40.0)
  TOUCH, CLOSED = TOUCH, CLOSED
  # The door is taller than the arm reaches over, and the arm starts on its inner side: the hand goes round the
  # door's free edge, far enough out and in that its 19 cm palm, turning on the way, clears it.
  VIA = tuple(TOUCH + np.array([x, ROUND_EDGE - PUSH_RADIUS, 0.0]) for x in ROUND_DEPTHS)
  # Off to the robot's right and turned a little to its left: centred and facing it, the open door's inner
  # face would pass within a palm's width of the hand's start pose.
  SPAWN_LOW, SPAWN_HIGH = (0.42, -0.18), (0.46, -0.12)
  YAW_OFFSET = np.radians(10.0)
  MAX_YAW = np.radians(10.0)

  def instructions(self, variation):
    self.check_variation(variation)
    return ("close fridge", "close the fridge", "shut the fridge", "close the fridge door", "swing the fridge door shut")
