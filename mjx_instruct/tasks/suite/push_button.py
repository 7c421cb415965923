"""push_button: press the single button (RLBench `push_button`).

A static base coloured with COLORS18[variation] and a spring plate; placed at a random spot and
yaw each episode. Success: the plate moved down more than 3 mm (it then turns green).
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.scene import TABLE_Z, SceneObjects
from mjx_instruct.tasks import colors, fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body
from mjx_instruct.tasks.registry import register

SPAWN_LOW, SPAWN_HIGH = (0.02, -0.25), (0.36, 0.25)


@struct.dataclass
class ButtonState:
  position: jax.Array  # (3,) button base on the table


@register
class PushButton(Task):
  name = "push_button"
  variation_count = 18
  max_steps = 4

  def objects(self):
    return SceneObjects(worldbody=fixtures.button_xml("button"))

  def setup(self, scene):
    super().setup(scene)
    self._plate = scene.joint_qpos("button_plate")

  def instructions(self, variation):
    c = colors.COLOR18_NAMES[self.check_variation(variation)]
    return (f"push the {c} button", f"push down the {c} button", f"press the button with the {c} base",
            f"press the {c} button")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH))
    pos = jnp.concatenate([xy, jnp.array([TABLE_Z])])
    yaw = jax.random.uniform(rng_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
    rgba = init.geom_rgba.at[self.scene.geom_id("button_base"), :3].set(jnp.asarray(colors.COLOR18_RGB)[variation])
    episode = place_body(init, self.scene.body_id("button"), pos, transforms.yaw_quat(yaw))
    return episode.replace(geom_rgba=rgba, task=ButtonState(position=pos))

  def evaluate(self, d, episode):
    pressed = fixtures.button_pressed(d, self._plate)
    plate = self.scene.geom_id("button_plate")
    rgba = episode.geom_rgba.at[plate].set(jnp.where(pressed, fixtures.PRESSED_RGBA, episode.geom_rgba[plate]))
    return pressed, episode.replace(geom_rgba=rgba)

  def expert(self, episode):
    base = episode.task.position
    return pad_plan([action(base + jnp.array([0, 0, 0.083]), 0.0),
                     action(base + jnp.array([0, 0, fixtures.press_height()]), 0.0)], self.max_steps)
