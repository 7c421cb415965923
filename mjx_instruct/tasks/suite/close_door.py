"""close_door: pull the open door shut by its lever handle (RLBench `close_door`).

The door in its frame from `open_door` (same frame, door, lever, placement 0.38-0.44 m out and yaw of
+-15 degrees; RLBench: +-45), with the door starting 30 degrees open, away from the robot, as in
RLBench, and no lock: the keeper is drawn only. Variations: 1. The expert waits 9 cm in front of the
lever's bar (RLBench: 6 cm), pointing at the open door and tilted 45 degrees down, closes its fingers
on the bar (which attaches the lever, a weld) and pulls the door round its hinge to shut in two macro
steps (RLBench: a 4-point arc). Success: the door is within 5 degrees of shut (RLBench: it moved more
than 25 of its 30 degrees).
"""

import numpy as np

from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import open_door

START = np.radians(30.0)
CLOSED = np.radians(5.0)


@register
class CloseDoor(open_door.Door):
  name = "close_door"
  variation_count = 1
  max_steps = 4
  START_ANGLE = START
  LOCKED = False

  def instructions(self, variation):
    self.check_variation(variation)
    return ("close the door", "shut the door", "grip the handle and pull the door shut",
            "use the handle to move the door closed")

  def evaluate(self, d, episode):
    return self.angle(d) < CLOSED, episode

  def expert(self, episode):
    return self.pull_to(episode, 0.0)

  def pull_to(self, episode, final_angle):
    """Grasp the lever (left up) and pull the door round to `final_angle` (rad) in two macro steps."""
    return self.handle_plan(episode, 0.0, [(final_angle - self.START_ANGLE) / 2, final_angle - self.START_ANGLE])
