"""move_hanger: move the coat hanger from one clothes rack to the other (RLBench `move_hanger`).

Two static clothes racks of `place_hanger_on_rack`, their 80 cm rails (h 53 cm) running along x
on either side of the robot, 80 cm apart; the coat hanger hangs on the right rail (-y), its plane
across the rail, at a random spot along it (x uniform in -0.1..0.18 m). One variation. Success:
the hanger's hook point is in the 1.25 m line region along the top of the left rail, and nothing
is grasped.

The expert comes down on the hook's knob, fingers closing along the rails, lifts the hook 3 cm
off the rail, carries it across to 3 cm above the left rail at the same x, lowers it to 3 mm above
the rail and lets go.
Differences from RLBench: the racks stand 80 cm apart (RLBench 83 cm) and the hanger's spot along
the rail is drawn from -0.1..0.18 m (RLBench -0.1..+0.3 m), so the top-down grasp stays in reach;
the grasp is top-down and the hook comes straight down onto the rail (RLBench: a tilted gripper
and a 6-point arc). The hanger's wires are drawn only, so they pass through the left rail on the
way across; only its hook's ceiling rests on the rails.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim.scene import TABLE_Z, SceneObjects
from mjx_instruct.tasks.base import pad_plan
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import place_hanger_on_rack as hanger

RAIL_Y = 0.4                      # the rails at y = -RAIL_Y (right, where the hanger starts) and +RAIL_Y
RACK_CENTER_X, RACK_HALF_LENGTH = 0.15, 0.4
HANGER_X_RANGE = (-0.1, 0.18)
RACK_YAW = np.pi / 2              # turns the racks' rails, and the hanger's bar direction, onto world x


@struct.dataclass
class MoveHangerState:
  contact: jax.Array   # (3,) top of the right rail where the hook rests at reset


@register
class MoveHanger(hanger.HangerTask):
  name = "move_hanger"
  variation_count = 1
  max_steps = 6

  def objects(self):
    racks = "".join(hanger.rack_xml(f"rack_{side}", RACK_CENTER_X, sign * RAIL_Y, RACK_YAW, RACK_HALF_LENGTH)
                    for side, sign in (("right", -1), ("left", 1)))
    return SceneObjects(worldbody=racks + hanger.hanger_xml(), graspables=self.graspables())

  def instructions(self, variation):
    self.check_variation(variation)
    # RLBench's first two strings run together where its list lacks a comma, kept as they are.
    return ("move hanger onto the other rackmove the hanger from one rack to the other",
            "put the hanger on the other rack", "pick up the hanger and place it on the other rack")

  def sample(self, rng, variation, init):
    x = jax.random.uniform(rng, (), minval=HANGER_X_RANGE[0], maxval=HANGER_X_RANGE[1])
    contact = jnp.array([x, -RAIL_Y, TABLE_Z + hanger.RAIL_TOP])
    return init.replace(qpos=self.hang(init.qpos, contact, RACK_YAW), task=MoveHangerState(contact=contact))

  def evaluate(self, d, episode):
    hung = hanger.on_rail(self.hook_point(d), jnp.array([RACK_CENTER_X, RAIL_Y, TABLE_Z + hanger.RAIL_Z]), RACK_YAW)
    return hung & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    contact = episode.task.contact
    return pad_plan(hanger.hang_and_release(contact, contact.at[1].set(RAIL_Y), RACK_YAW), self.max_steps)
