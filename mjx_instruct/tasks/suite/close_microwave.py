"""close_microwave: push the open microwave door shut (RLBench `close_microwave`).

The microwave of `open_microwave` (same shell, door, placement and yaw of +-15 degrees); the door
starts 40 degrees open, as in RLBench. Variations: 1. The expert closes its hand above the open
door, comes down on the door's outer face (the side facing the robot) near its middle, fingers
pointing down and the closed pads flat against the face, and sweeps it shut in two macro steps
around the hinge; nothing is grasped. Success: the door is within 5 degrees of shut (RLBench: it
moved more than 40 degrees, from 40; a hinge at its stop cannot move further, so we leave a margin).
"""

import numpy as np

from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import open_microwave as mw

CLOSED = np.radians(5.0)
PUSH_RADIUS = 0.2          # contact point from the hinge, along the door
PUSH_HEIGHT = 0.22         # TCP above the table: the pads cover the door's top 4 cm, the palm clears it
PAD_HALF_THICK = 0.011     # closed pads, half their extent along the door's normal
PRESS = 0.003              # the pads sink this far into the face, so the push reaches the stop
# The TCP touching the shut door's outer face, appliance frame.
TOUCH = mw.DOOR_PIVOT + np.array([-mw.DOOR_HALF[0] - PAD_HALF_THICK + PRESS, -PUSH_RADIUS, PUSH_HEIGHT])


@register
class CloseMicrowave(hinged.PushedShutDoor, mw.Microwave):
  name = "close_microwave"
  variation_count = 1
  max_steps = 4
  START_ANGLE = np.radians(40.0)
  TOUCH, CLOSED = TOUCH, CLOSED
  VIA = (TOUCH + np.array([0.0, 0.0, 0.1]),)   # the door is low: the hand closes above the spot where it comes down

  def instructions(self, variation):
    self.check_variation(variation)
    return ("close microwave", "shut the microwave", "close the microwave door", "push the microwave door shut")
