"""open_drawer: open the bottom, middle or top drawer of a chest (RLBench `open_drawer`).

A static chest (37.5 cm cube of 7 mm panels on 9 cm legs, drawn only) with three drawers on
slide joints (0-28 cm) whose fronts and handles collide with the gripper. The chest faces the
robot with a random yaw of +-22.5 degrees and a random spot. The gripper approaches the handle
from the front, pitched 45 degrees down, the fingers closing sideways on the vertical handle bar; closing attaches the drawer (weld),
as RLBench attaches grasped objects. Success: the chosen drawer moved more than 15 cm.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, gripper_wordings, pad_plan, place_body
from mjx_instruct.tasks.registry import register

POSITIONS = ("bottom", "middle", "top")
DRAWER_HEIGHTS = (0.16, 0.28, 0.40)  # drawer centres above the table
HALF = 0.1875                         # chest half width
HANDLE_OUT = 0.06                     # handle centre in front of the drawer front: room for the open fingers
MAX_YAW = np.pi / 8
APPROACH_PITCH = np.pi / 4


def _chest_xml() -> str:
  vis = collision_attrs("visual")
  wood = 'rgba="0.55 0.38 0.25 1"'
  h0 = 0.09  # legs
  panels = [  # (half sizes, centre) of the frame in the chest frame; the front (-x) stays open
      ((HALF, HALF, 0.0035), (0, 0, h0 + 2 * HALF)), ((HALF, HALF, 0.0035), (0, 0, h0)),
      ((HALF, 0.0035, HALF), (0, HALF, h0 + HALF)), ((HALF, 0.0035, HALF), (0, -HALF, h0 + HALF)),
      ((0.0035, HALF, HALF), (HALF, 0, h0 + HALF))]
  frame = "".join(f'<geom type="box" size="{a} {b} {c}" pos="{x} {y} {z}" {wood} {vis}/>'
                  for (a, b, c), (x, y, z) in panels)
  legs = "".join(f'<geom type="box" size="0.015 0.015 {h0 / 2}" pos="{x} {y} {h0 / 2}" {wood} {vis}/>'
                 for x in (-0.16, 0.16) for y in (-0.16, 0.16))
  drawers = ""
  for name, h in zip(POSITIONS, DRAWER_HEIGHTS):
    drawers += (
        f'<body name="{name}_drawer" pos="0 0 {h}">'
        f'<joint name="{name}_drawer" type="slide" axis="-1 0 0" range="0 0.28" damping="20"/>'
        f'<inertial pos="0 0 0" mass="2.1" diaginertia="0.05 0.05 0.05"/>'
        f'<geom name="{name}_front" type="box" size="0.006 0.182 0.058" pos="{-HALF + 0.006} 0 0" '
        f'rgba="0.72 0.55 0.38 1" {collision_attrs("articulated")}/>'
        f'<geom type="box" size="0.18 0.178 0.004" pos="0 0 -0.054" {wood} {vis}/>'
        f'<geom type="box" size="0.18 0.004 0.05" pos="0 0.176 0" {wood} {vis}/>'
        f'<geom type="box" size="0.18 0.004 0.05" pos="0 -0.176 0" {wood} {vis}/>'
        f'<geom name="{name}_handle" type="box" size="0.008 0.007 0.04" pos="{-HALF - HANDLE_OUT} 0 0" '
        f'rgba="0.15 0.15 0.15 1" {collision_attrs("articulated")}/>'
        f'<geom type="box" size="{HANDLE_OUT / 2} 0.006 0.006" pos="{-HALF - HANDLE_OUT / 2} 0 0.035" rgba="0.15 0.15 0.15 1" {vis}/>'
        f'<geom type="box" size="{HANDLE_OUT / 2} 0.006 0.006" pos="{-HALF - HANDLE_OUT / 2} 0 -0.035" rgba="0.15 0.15 0.15 1" {vis}/>'
        f'<site name="{name}_handle" pos="{-HALF - HANDLE_OUT} 0 0" size="0.005" rgba="0 0 0 0" group="4"/>'
        f'</body>')
  return f'<body name="chest" pos="0.45 0 {TABLE_Z}">{frame}{legs}{drawers}</body>'


@struct.dataclass
class DrawerState:
  handle: jax.Array      # (3,) chosen handle at reset, world frame
  pull_dir: jax.Array    # (3,) unit opening direction, world frame
  yaw: jax.Array         # () chest yaw


@register
class OpenDrawer(Task):
  name = "open_drawer"
  variation_count = 3
  max_steps = 5

  def objects(self):
    return SceneObjects(worldbody=_chest_xml(),
                        graspables=tuple(Graspable(f"{p}_drawer", f"{p}_handle") for p in POSITIONS))

  def setup(self, scene):
    super().setup(scene)
    self._slides = jnp.array([scene.joint_qpos(f"{p}_drawer") for p in POSITIONS])

  def instructions(self, variation):
    p = POSITIONS[self.check_variation(variation)]
    return (f"open {p} drawer", f"grip the {p} handle and pull the {p} drawer open", f"slide the {p} drawer open")

  def tuned_instructions(self, variation, style):
    """Ours, in the step-by-step form of the paper's Table 4 (which has none for this task)."""
    p = POSITIONS[self.check_variation(variation)]

    def text(gripper):
      if style == "tuned_short":
        return f"move {gripper} close to the {p} handle, grasp the {p} handle, then pull the {p} drawer open"
      return (f"move {gripper} closer to the handle of the {p} drawer, ignoring the other two drawers, close "
              f"{gripper} on the {p} handle, then pull {gripper} straight back until the {p} drawer slides open")
    return gripper_wordings(text, style)

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array([0.48, -0.12]), maxval=jnp.array([0.54, 0.12]))
    # Turn the chest towards the robot's base so every handle faces the arm, then jitter the yaw.
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
    chest = jnp.append(xy, TABLE_Z)
    quat = transforms.yaw_quat(yaw)
    height = jnp.asarray(DRAWER_HEIGHTS)[variation]
    handle = chest + transforms.quat_rotate(quat, jnp.array([-HALF - HANDLE_OUT, 0.0, 0.0])) + jnp.array([0, 0, height])
    pull = transforms.quat_rotate(quat, jnp.array([-1.0, 0.0, 0.0]))
    episode = place_body(init, self.scene.body_id("chest"), chest, quat)
    return episode.replace(task=DrawerState(handle=handle, pull_dir=pull, yaw=yaw))

  def evaluate(self, d, episode):
    opened = d.qpos[self._slides]
    return opened[episode.variation] > 0.15, episode

  def expert(self, episode):
    s = episode.task
    # The hand approaches the handle pitched APPROACH_PITCH below horizontal (a level approach
    # this close to the base is outside the Panda's comfortable workspace), fingers closing
    # sideways on the vertical bar so the wide palm stays clear of the drawers above and below.
    y_axis = jnp.cross(jnp.array([0.0, 0.0, 1.0]), s.pull_dir)
    approach = -jnp.cos(APPROACH_PITCH) * s.pull_dir - jnp.sin(APPROACH_PITCH) * jnp.array([0.0, 0.0, 1.0])
    x_axis = jnp.cross(y_axis, approach)
    quat = _mat_to_quat(jnp.stack([x_axis, y_axis, approach], axis=1))
    return pad_plan([action(s.handle - 0.09 * approach, 1.0, quat=quat), action(s.handle, 0.0, quat=quat),
                     action(s.handle + 0.237 * s.pull_dir, 0.0, quat=quat)], self.max_steps)


def _mat_to_quat(r):
  """Unit quaternion (w, x, y, z) of a proper rotation matrix (columns = body axes in world)."""
  w = jnp.sqrt(jnp.maximum(1.0 + r[0, 0] + r[1, 1] + r[2, 2], 1e-12)) / 2
  x = jnp.sqrt(jnp.maximum(1.0 + r[0, 0] - r[1, 1] - r[2, 2], 0.0)) / 2 * jnp.sign(r[2, 1] - r[1, 2])
  y = jnp.sqrt(jnp.maximum(1.0 - r[0, 0] + r[1, 1] - r[2, 2], 0.0)) / 2 * jnp.sign(r[0, 2] - r[2, 0])
  z = jnp.sqrt(jnp.maximum(1.0 - r[0, 0] - r[1, 1] + r[2, 2], 0.0)) / 2 * jnp.sign(r[1, 0] - r[0, 1])
  return transforms.quat_normalize(jnp.stack([w, x, y, z]))
