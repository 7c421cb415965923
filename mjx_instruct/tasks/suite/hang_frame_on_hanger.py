"""hang_frame_on_hanger: hang the picture frame on the peg in the wall (RLBench `hang_frame_on_hanger`).

The wall, peg and 0.5 kg picture frame of `take_frame_off_hanger`. The wall faces the robot (yaw
0) at a random spot; the frame stands upright on its kickstand 18 cm to the right of the peg
(-y), as far out from the wall as it would hang. One variation. Success: the frame's hook (the
middle of its ceiling's underside) is in a 10 cm long, 1 cm radius cylinder along the peg,
centred 8 cm out from the wall, and nothing is grasped.

The expert comes at the frame's left edge level from the side, grips it across the panel, lifts
it 20 cm, brings the hook 6 cm in front of the peg's end, 3 mm above hanging height, slides it
straight along the peg to where the frame hangs and lets go: the hook drops onto the peg.
Differences from RLBench: an approach pose before the grasp; the frame hangs on a box-shaped
peg collider (drawn as a capsule) that only the hook's ceiling touches, so hanging is plumb and
still, and the cylinder region is measured from the hook's contact point.
"""

import jax
import jax.numpy as jnp

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks.base import action, pad_plan
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import take_frame_off_hanger as frame

WALL_LOW, WALL_HIGH = (0.245, -0.2), (0.345, 0.02)   # the peg's foot (x, y); the frame's poses stay in reach
STAND_RIGHT = 0.18           # the standing frame's centre to the right of the peg
LIFT = 0.20
IN_FRONT = 0.06              # the hook this far in front of the peg's end before sliding on
ABOVE_PEG = 0.003            # the hook slides on this far above its resting height
HOOK_OUT = frame.PANEL_OUT - frame.HOOK_BEHIND                     # where the hook hangs, out from the wall
REGION_HALF_LENGTH, REGION_RADIUS = 0.05, frame.PEG_RADIUS + 0.005


@register
class HangFrameOnHanger(frame.FrameScene):
  name = "hang_frame_on_hanger"
  variation_count = 1
  max_steps = 6

  def instructions(self, variation):
    self.check_variation(variation)
    return ("hang frame on hanger", "hang the picture up", "hang the picture frame up on the wall",
            "place the frame on the hanger")

  def sample(self, rng, variation, init):
    wall = jnp.append(jax.random.uniform(rng, (2,), minval=jnp.array(WALL_LOW), maxval=jnp.array(WALL_HIGH)), TABLE_Z)
    yaw = jnp.float32(0.0)
    return self.place(init, wall, yaw, frame.to_world(wall, yaw, [-frame.PANEL_OUT, -STAND_RIGHT, 0.0]))

  def evaluate(self, d, episode):
    hook = self.hook_local(d, episode)
    along = jnp.abs(hook[0] + HOOK_OUT) <= REGION_HALF_LENGTH
    across = jnp.linalg.norm(hook[1:] - jnp.array([0.0, frame.PEG_Z])) <= REGION_RADIUS
    return along & across & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    s = episode.task
    quat = frame.grasp_quat(s.yaw)
    grasp = frame.grasp_point(s.frame, s.yaw)
    approach = grasp + frame.wall_vector(s.yaw, [0.0, frame.APPROACH, 0.0])
    hung = frame.grasp_point(frame.hanging_origin(s.wall, s.yaw) + jnp.array([0.0, 0.0, ABOVE_PEG]), s.yaw)
    # In front of the peg: the hook's near face IN_FRONT beyond the peg's end.
    back = frame.PEG_LENGTH + frame.PEG_RADIUS + IN_FRONT + frame.HOOK_HALF[0] - HOOK_OUT
    in_front = hung + frame.wall_vector(s.yaw, [-back, 0.0, 0.0])
    return pad_plan([action(approach, 1.0, quat=quat), action(grasp, 0.0, quat=quat),
                     action(grasp + jnp.array([0.0, 0.0, LIFT]), 0.0, quat=quat), action(in_front, 0.0, quat=quat),
                     action(hung, 1.0, quat=quat)], self.max_steps)
