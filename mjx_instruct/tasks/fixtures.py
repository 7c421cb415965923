"""Reusable task parts built from primitives: spring buttons, static markers."""

import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z

BUTTON_PLATE_REST = 0.029    # plate top above the table (m)
BUTTON_PRESS_DEPTH = 0.003   # RLBench counts a press past 3 mm
BUTTON_TRAVEL = 0.007
PRESSED_RGBA = np.array([0.0, 1.0, 0.0, 1.0], np.float32)
FINGERTIP_BEYOND_TCP = 0.009  # finger pads reach this far past the TCP


def button_xml(name: str, rgba: str = "0.5 0.5 0.5 1") -> str:
  """A static coloured base (10 x 10 x 2 cm, placed per episode) with a spring plate on a vertical slide.

  Geoms: `{name}_base` (coloured) and `{name}_plate` (red, turns green when pressed);
  joint `{name}_plate`. The plate collides as a 4 x 4 cm box; its disc is drawn only.
  """
  return (
      f'<body name="{name}" pos="0 0 {TABLE_Z}">'
      f'<geom name="{name}_base" type="box" size="0.05 0.05 0.01" pos="0 0 0.01" rgba="{rgba}" '
      f'{collision_attrs("visual")}/>'
      f'<body name="{name}_plate_body" pos="0 0 {BUTTON_PLATE_REST - 0.004}">'
      f'<joint name="{name}_plate" type="slide" axis="0 0 1" range="-{BUTTON_TRAVEL} 0.01" stiffness="500" '
      f'damping="5"/>'
      f'<geom name="{name}_plate" type="cylinder" size="0.028 0.004" rgba="1 0 0 1" mass="0.02" '
      f'{collision_attrs("visual")}/>'
      f'<geom type="box" size="0.02 0.02 0.004" rgba="0 0 0 0" group="3" mass="0" '
      f'{collision_attrs("articulated")}/>'
      f'</body></body>')


def button_pressed(d, plate_qpos_adr) -> jnp.ndarray:
  return d.qpos[plate_qpos_adr] < -BUTTON_PRESS_DEPTH


def press_height() -> float:
  """TCP height above the table that pushes the plate 6 mm down with closed fingers."""
  return BUTTON_PLATE_REST - 0.006 + FINGERTIP_BEYOND_TCP


def marker_xml(name: str, geom_type: str, size: str, rgba: str = "1 1 1 1") -> str:
  """A static, non-colliding marker placed per episode (targets, goal squares)."""
  return (f'<body name="{name}" pos="0 0 {TABLE_Z + 0.3}">'
          f'<geom name="{name}" type="{geom_type}" size="{size}" rgba="{rgba}" {collision_attrs("visual")}/>'
          f'</body>')


def hand_quat(approach, closing) -> jnp.ndarray:
  """TCP quaternion (w, x, y, z) whose approach axis (hand z) is `approach` and whose fingers close along `closing`.

  Both (3,) world vectors; `closing` is made orthogonal to `approach`, so it need only not be parallel to it.
  """
  z = approach / jnp.linalg.norm(approach)
  y = closing - jnp.dot(closing, z) * z
  y = y / jnp.linalg.norm(y)
  r = jnp.stack([jnp.cross(y, z), y, z], axis=1)  # columns: hand axes in the world frame
  # Shepperd's method, branch-free: the largest of the four candidates is the best conditioned.
  t = jnp.array([1.0 + r[0, 0] + r[1, 1] + r[2, 2], 1.0 + r[0, 0] - r[1, 1] - r[2, 2],
                 1.0 - r[0, 0] + r[1, 1] - r[2, 2], 1.0 - r[0, 0] - r[1, 1] + r[2, 2]])
  candidates = jnp.stack([
      jnp.array([t[0], r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]),
      jnp.array([r[2, 1] - r[1, 2], t[1], r[0, 1] + r[1, 0], r[0, 2] + r[2, 0]]),
      jnp.array([r[0, 2] - r[2, 0], r[0, 1] + r[1, 0], t[2], r[1, 2] + r[2, 1]]),
      jnp.array([r[1, 0] - r[0, 1], r[0, 2] + r[2, 0], r[1, 2] + r[2, 1], t[3]])])
  k = jnp.argmax(t)
  q = candidates[k] / (2.0 * jnp.sqrt(jnp.maximum(t[k], 1e-12)))
  return q * jnp.where(q[0] < 0, -1.0, 1.0)


def pitched_quat(direction, pitch) -> jnp.ndarray:
  """TCP quaternion approaching along horizontal `direction` (3,), tilted `pitch` rad downwards, fingers closing
  horizontally across it. At pitch pi/2 and direction +x this is TOP_DOWN, so the wrist stays on the branch of
  the top-down grasps."""
  d = direction / jnp.linalg.norm(direction)
  up = jnp.array([0.0, 0.0, 1.0])
  return hand_quat(jnp.cos(pitch) * d - jnp.sin(pitch) * up, jnp.cross(d, up))


def axial_quat(axis, closing, roll) -> jnp.ndarray:
  """TCP quaternion facing a knob or crank that turns about `axis` (3,): the hand points along -axis, its fingers
  close along `closing` (3,), and it is then turned by `roll` rad about `axis` (right-hand rule)."""
  return transforms.quat_mul(transforms.quat_from_axis_angle(axis, roll), hand_quat(-axis, closing))
