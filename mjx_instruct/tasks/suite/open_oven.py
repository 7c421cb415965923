"""open_oven: pull the oven door down open (RLBench `open_oven`).

The oven of `turn_oven_on` (30 x 44 x 32 cm, facing the robot at a random spot, yaw +-15 degrees;
RLBench: 43 x 57 x 60 cm, yaw +-45). Its door (40 x 1.2 x 20 cm, 1.5 kg; RLBench 55 x 35 x 1.2 cm,
2.3 kg) hangs on a hinge along its bottom edge, range 0-90 degrees, with a handle bar along its top
2.5 cm off the face. The hinge is stiff (friction 0.6 N m): the door stays wherever it is left up to
24 degrees open, and falls fully open from further. Variations: 1. Success: the door is within 10
degrees of horizontal and nothing is grasped (RLBench: the door in its fully-open region, nothing
grasped).

The expert comes down on the handle from above, fingers straddling the bar (closing attaches the
door), carries the hand round the hinge to 40 degrees in two macro steps, lets go and moves up, and
gravity lowers the door the rest of the way (RLBench releases at its arc's end and then presses the
door down with the hand).
"""

import numpy as np

from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.base import pad_plan
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import turn_oven_on as oven

OPENED = np.radians(80.0)
ARC = np.radians([20.0, 40.0])
PREGRASP = 0.06
BACK_OFF = 0.1


@register
class OpenOven(oven.Oven):
  name = "open_oven"
  variation_count = 1
  max_steps = 7

  def instructions(self, variation):
    self.check_variation(variation)
    return ("open the oven", "open the oven door", "grab hold of the the handle and pull the oven door open")

  def evaluate(self, d, episode):
    return (self.angle(d) > OPENED) & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    return self.pull_down(episode, ARC)

  def pull_down(self, episode, arc):
    """Grasp the handle from above, carry it round the hinge through the door angles `arc` (rad), let go and
    move straight up."""
    s = episode.task
    steps = hinged.grasp_and_swing(s.hinge, s.grasp, self.fixture_dir(episode, [1.0, 0.0, 0.0]), arc, PREGRASP)
    released = steps[-1].at[-1].set(1.0)
    away = released.at[2].add(BACK_OFF)
    return pad_plan(steps + [released, away], self.max_steps)
