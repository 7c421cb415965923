"""close_microwave: push the open microwave door shut (RLBench `close_microwave`).

The microwave of `open_microwave` (same shell, door, placement and yaw of +-15 degrees); the door
starts 40 degrees open, as in RLBench. Variations: 1. The expert closes its hand above the open
door, comes down on the door's outer face (the side facing the robot) near its middle, fingers
pointing down and the closed pads flat against the face, and sweeps it shut in two macro steps
around the hinge; nothing is grasped. Success: the door is within 5 degrees of shut (RLBench: it
moved more than 40 degrees, from 40; a hinge at its stop cannot move further, so we leave a margin).
"""

import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim import transforms
from mjx_instruct.sim.scene import SceneObjects
from mjx_instruct.tasks import fixtures, hinged
from mjx_instruct.tasks.base import action, pad_plan
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import open_microwave as mw

START_OPEN = np.radians(40.0)
CLOSED = np.radians(5.0)
PUSH_RADIUS = 0.2          # contact point from the hinge, along the door
PUSH_HEIGHT = 0.22         # TCP above the table: the pads cover the door's top 4 cm, the palm clears it
PAD_HALF_THICK = 0.011     # closed pads, half their extent along the door's normal
PRESS = 0.003              # the pads sink this far into the face, so the push reaches the stop
LEAD = np.radians(5.0)     # the hand comes down this much farther open than the door
ABOVE = 0.1


@register
class CloseMicrowave(mw.OpenMicrowave):
  name = "close_microwave"
  variation_count = 1
  max_steps = 4

  def objects(self):
    return SceneObjects(worldbody=mw.microwave_xml())   # pushed, never grasped

  def instructions(self, variation):
    self.check_variation(variation)
    return ("close microwave", "shut the microwave", "close the microwave door", "push the microwave door shut")

  def sample(self, rng, variation, init):
    episode = super().sample(rng, variation, init)
    return episode.replace(qpos=episode.qpos.at[self._door].set(START_OPEN))

  def evaluate(self, d, episode):
    return self.door_angle(d) < CLOSED, episode

  def expert(self, episode):
    return self.push_plan(episode, 0.0)

  def push_plan(self, episode, final_angle):
    """Come down beside the open door, then push it round to `final_angle` (rad, door angle)."""
    s = episode.task
    rotate = lambda v: transforms.quat_rotate(s.fixture_quat, jnp.asarray(v, jnp.float32))
    # The TCP touching the shut door's outer face, and its pose; the door's angles carry both round.
    local = mw.DOOR_PIVOT + np.array([-mw.DOOR_HALF[0] - PAD_HALF_THICK + PRESS, -PUSH_RADIUS, PUSH_HEIGHT])
    shut_pos = episode.body_pos[self.scene.body_id("microwave")] + rotate(local)
    shut_quat = fixtures.hand_quat(jnp.array([0.0, 0.0, -1.0]), rotate([0.0, 1.0, 0.0]))
    lead = START_OPEN + LEAD
    start_pos, start_quat = hinged.swing_point(s.hinge, shut_pos, lead), hinged.swing_quat(s.hinge, shut_quat, lead)
    steps = [action(start_pos + jnp.array([0.0, 0.0, ABOVE]), 0.0, quat=start_quat),
             action(start_pos, 0.0, quat=start_quat)]
    turns = jnp.array([(START_OPEN + final_angle) / 2, final_angle]) - lead
    steps += hinged.arc_actions(s.hinge, start_pos, start_quat, turns, 0.0)
    return pad_plan(steps, self.max_steps)
