"""lamp_on: press the lamp's push button to switch the light on (RLBench `lamp_on`).

A static desk lamp (base, pole, arm, shade, bulb; drawn only: the expert ignores it, as RLBench's
does) and a spring push button (the `push_button` button) 23 cm to the lamp's left, joined by a
cable. The whole model gets a random spot and yaw each episode (yaws that would put the lamp
behind the workspace are turned round). Variations: 1. The bulb shows black and turns white once
the button is pressed. Success: the button plate moved down more than 3 mm.
Only the button is physical, as in RLBench.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, SceneObjects
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body
from mjx_instruct.tasks.registry import register

SPAWN_LOW, SPAWN_HIGH = (0.02, -0.25), (0.36, 0.25)  # the button
BUTTON_OFFSET = 0.23   # button to the lamp's left (+y of the lamp frame)
LAMP_MIN_X = -0.08     # keeps the lamp clear of the robot's base
LIGHT_OFF = (0.0, 0.0, 0.0, 1.0)
LIGHT_ON = (1.0, 1.0, 1.0, 1.0)


def lamp_xml() -> str:
  """A desk lamp drawn from primitives (no collisions), base centre at the body origin; geom `lamp_bulb`."""
  vis = collision_attrs("visual")
  metal = 'rgba="0.25 0.27 0.3 1"'
  return (
      f'<body name="lamp" pos="0 0 {TABLE_Z}">'
      f'<geom type="box" size="0.07 0.07 0.012" pos="0 0 0.012" {metal} {vis}/>'
      f'<geom type="capsule" size="0.008" fromto="0 0 0.02 0 0 0.34" {metal} {vis}/>'
      f'<geom type="capsule" size="0.007" fromto="0 0 0.34 0.12 0 0.30" {metal} {vis}/>'
      f'<geom type="box" size="0.05 0.05 0.035" pos="0.14 0 0.28" rgba="0.1 0.35 0.3 1" {vis}/>'
      f'<geom name="lamp_bulb" type="sphere" size="0.025" pos="0.14 0 0.235" rgba="{" ".join(map(str, LIGHT_OFF))}" '
      f'{vis}/>'
      f'<geom type="capsule" size="0.004" fromto="0 0.07 0.004 0 {BUTTON_OFFSET - 0.05} 0.004" rgba="0.05 0.05 0.05 1" '
      f'{vis}/>'
      f'</body>')


@struct.dataclass
class LampState:
  button: jax.Array  # (3,) button base on the table
  lamp: jax.Array    # (3,) lamp base on the table


@register
class LampOn(Task):
  name = "lamp_on"
  variation_count = 1
  max_steps = 4
  light_before, light_after = LIGHT_OFF, LIGHT_ON

  def objects(self):
    return SceneObjects(worldbody=lamp_xml() + fixtures.button_xml("lamp_button"))

  def setup(self, scene):
    super().setup(scene)
    self._plate = scene.joint_qpos("lamp_button_plate")
    self._bulb = scene.geom_id("lamp_bulb")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("turn on the light", "press the button to turn on the lamp", "press the light switch", "turn the lamp on",
            "close the gripper and press on the button until the light turns on")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH))
    button = jnp.append(xy, TABLE_Z)
    yaw = jax.random.uniform(rng_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
    offset = lambda yaw: transforms.quat_rotate(transforms.yaw_quat(yaw), jnp.array([0.0, -BUTTON_OFFSET, 0.0]))
    yaw = jnp.where((button + offset(yaw))[0] < LAMP_MIN_X, yaw + jnp.pi, yaw)
    quat = transforms.yaw_quat(yaw)
    lamp = button + offset(yaw)
    episode = place_body(init, self.scene.body_id("lamp_button"), button, quat)
    episode = place_body(episode, self.scene.body_id("lamp"), lamp, quat)
    rgba = episode.geom_rgba.at[self._bulb].set(jnp.asarray(self.light_before))
    return episode.replace(geom_rgba=rgba, task=LampState(button=button, lamp=lamp))

  def evaluate(self, d, episode):
    pressed = fixtures.button_pressed(d, self._plate)
    bulb = jnp.where(pressed, jnp.asarray(self.light_after), episode.geom_rgba[self._bulb])
    return pressed, episode.replace(geom_rgba=episode.geom_rgba.at[self._bulb].set(bulb))

  def expert(self, episode):
    button = episode.task.button
    return pad_plan([action(button + jnp.array([0, 0, 0.083]), 0.0),
                     action(button + jnp.array([0, 0, fixtures.press_height()]), 0.0)], self.max_steps)
