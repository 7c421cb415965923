"""reach_target: move the gripper tip to the sphere of the named colour (RLBench `reach_target`).

Three static, non-colliding spheres (5 cm) float at random 3-D positions at least 20 cm apart;
variation i colours the target with RLBench colour i, the two distractors take other colours.
Success: the TCP is within a cylinder (radius 5 cm, height 8 cm) centred on the target.
Tuned instructions (ours: the paper prints step-by-step templates for push_buttons and stack_blocks
only) spell out the same motion in the paper's wording.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim.scene import TABLE_Z, SceneObjects
from mjx_instruct.tasks import colors, fixtures, placement
from mjx_instruct.tasks.base import Episode, Task, action, gripper_wordings, pad_plan
from mjx_instruct.tasks.registry import register

SPAWN_LOW = (0.0, -0.28, TABLE_Z + 0.12)
SPAWN_HIGH = (0.38, 0.28, TABLE_Z + 0.45)


@struct.dataclass
class ReachState:
  target: jax.Array  # (3,) target sphere centre


@register
class ReachTarget(Task):
  name = "reach_target"
  variation_count = 20
  max_steps = 3
  _SPHERES = ("target", "distractor0", "distractor1")

  def objects(self):
    return SceneObjects(worldbody="".join(fixtures.marker_xml(s, "sphere", "0.025") for s in self._SPHERES))

  def instructions(self, variation):
    c = colors.COLOR_NAMES[self.check_variation(variation)]
    return (f"reach the {c} target", f"touch the {c} ball with the panda gripper", f"reach the {c} sphere")

  def tuned_instructions(self, variation, style):
    c = colors.COLOR_NAMES[self.check_variation(variation)]

    def text(gripper):
      if style == "tuned_short":
        return f"move {gripper} close to the {c} sphere, then touch the {c} sphere"
      return (f"move {gripper} closer to {c} sphere, ignoring the other two spheres, then put the tip of {gripper} "
              f"inside {c} sphere")
    return gripper_wordings(text, style)

  def sample(self, rng, variation, init):
    rng_xy, rng_z, rng_col = jax.random.split(rng, 3)
    xy = placement.sample_separated(rng_xy, 3, SPAWN_LOW[:2], SPAWN_HIGH[:2], 0.2)
    z = jax.random.uniform(rng_z, (3, 1), minval=SPAWN_LOW[2], maxval=SPAWN_HIGH[2])
    pos = jnp.concatenate([xy, z], axis=1)
    bodies = jnp.array([self.scene.body_id(s) for s in self._SPHERES])
    others = placement.sample_distinct(rng_col, 2, len(colors.COLOR_NAMES), variation)
    rgb = jnp.asarray(colors.COLOR_RGB)[jnp.concatenate([variation[None], others])]
    rgba = init.geom_rgba.at[jnp.array([self.scene.geom_id(s) for s in self._SPHERES]), :3].set(rgb)
    return init.replace(body_pos=init.body_pos.at[bodies].set(pos), geom_rgba=rgba,
                        task=ReachState(target=pos[0]))

  def evaluate(self, d, episode: Episode):
    offset = self.tcp_position(d) - episode.task.target
    return (jnp.linalg.norm(offset[:2]) < 0.05) & (jnp.abs(offset[2]) < 0.04), episode

  def expert(self, episode):
    return pad_plan([action(episode.task.target, 1.0)], self.max_steps)
