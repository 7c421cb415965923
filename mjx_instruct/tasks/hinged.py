"""Hinged doors and lids (microwave, fridge, box, laptop, toilet seat, oven, grill, door): MJCF for a
panel on a hinge, and the geometry of a hand that moves with it.

A hinged part is a body on a hinge joint, nested in a static fixture body that the task places per
episode (see `base.py`: fixtures are joint-free, their pose is overridden through body_pos/body_quat).
The part's body frame has its origin on the hinge line and the fixture's orientation, so its geoms are
written in fixture coordinates relative to the hinge. Hinge angles are measured from qpos0 (the pose
written in the MJCF), so a task opens a part at reset by writing its qpos, never by editing qpos0.

Opening experts weld the gripper to a handle and then carry the hand around the hinge line: at each
angle the hand's pose is its grasp pose rotated about the hinge (`arc_actions`), so the weld never
has to fight the hinge. Closing experts push the panel with a closed hand along the same kind of arc.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import ROBOT_BASE
from mjx_instruct.tasks.base import action


def _fmt(values) -> str:
  return " ".join(f"{float(v):.6g}" for v in np.ravel(values))


def box_geom(half, pos, rgba: str, kind: str = "visual", name: str | None = None, mass: float | None = None) -> str:
  """One box geom; `kind` is a collision kind of `collision_attrs`. A part's mass sits on its colliding panel."""
  named = f'name="{name}" ' if name else ""
  weight = f'mass="{mass}" ' if mass is not None else 'mass="0" '
  return (f'<geom {named}type="box" size="{_fmt(half)}" pos="{_fmt(pos)}" rgba="{rgba}" {weight}'
          f'{collision_attrs(kind)}/>')


def handle_xml(name: str, center, bar_half, standoff, grasp=None, rgba: str = "0.15 0.15 0.15 1") -> str:
  """A graspable bar `{name}_handle` (articulated collision) held off its panel by two drawn posts.

  center (3,): bar centre in the hinge-body frame; bar_half (3,): its half sizes (the long axis is
  the largest); standoff (3,): vector from the panel face to the bar centre (along one axis).
  Adds the site `{name}_handle` at `grasp` (default: the bar centre), the grasp site of a `Graspable`:
  the controller attaches the part when that site is between the closing fingers.
  """
  center, bar_half, standoff = (np.asarray(v, float) for v in (center, bar_half, standoff))
  grasp = center if grasp is None else np.asarray(grasp, float)
  long_axis = int(np.argmax(bar_half))
  along = np.eye(3)[long_axis] * bar_half[long_axis] * 0.8
  post_half = np.where(np.abs(standoff) > 0, np.abs(standoff) / 2, 0.005)
  posts = "".join(box_geom(post_half, center - standoff / 2 + s * along, rgba) for s in (-1, 1))
  return (box_geom(bar_half, center, rgba, "articulated", name=f"{name}_handle", mass=0.05) + posts +
          f'<site name="{name}_handle" pos="{_fmt(grasp)}" size="0.005" rgba="0 0 0 0" group="4"/>')


def hinged_body_xml(name: str, pivot, axis, range_rad, geoms: str, damping: float = 1.0,
                    extra: str = "") -> str:
  """Body `name` on hinge joint `name` through `pivot` (fixture frame) about `axis`, holding `geoms`.

  range_rad: (low, high) joint limits; positive angles turn the part about `axis` by the right-hand rule.
  `extra` is appended inside the body (e.g. sites).
  """
  low, high = range_rad
  return (f'<body name="{name}" pos="{_fmt(pivot)}">'
          f'<joint name="{name}" type="hinge" axis="{_fmt(axis)}" range="{low:.6g} {high:.6g}" damping="{damping}" '
          f'armature="0.01" solreflimit="0.005 1"/>'
          f'{geoms}{extra}</body>')


@struct.dataclass
class HingeFrame:
  """A hinge line in the world frame."""
  pivot: jax.Array   # (3,) a point on the hinge line
  axis: jax.Array    # (3,) unit axis; positive joint angles turn about it (right-hand rule)


def hinge_frame(fixture_pos, fixture_quat, local_pivot, local_axis) -> HingeFrame:
  """The world hinge line of a part hinged at `local_pivot` about `local_axis` in a fixture at this pose."""
  pivot = fixture_pos + transforms.quat_rotate(fixture_quat, jnp.asarray(local_pivot, jnp.float32))
  axis = transforms.quat_rotate(fixture_quat, jnp.asarray(local_axis, jnp.float32))
  return HingeFrame(pivot=pivot, axis=axis / jnp.linalg.norm(axis))


def swing_point(frame: HingeFrame, point, angle) -> jax.Array:
  """Where `point` (3,), fixed to the part, goes when the part turns by `angle` more."""
  q = transforms.quat_from_axis_angle(frame.axis, angle)
  return frame.pivot + transforms.quat_rotate(q, point - frame.pivot)


def swing_quat(frame: HingeFrame, quat, angle) -> jax.Array:
  """An orientation (4,) fixed to the part, after the part turns by `angle` more."""
  return transforms.quat_mul(transforms.quat_from_axis_angle(frame.axis, angle), quat)


def arc_actions(frame: HingeFrame, pos, quat, angles, open_fraction: float) -> list[jax.Array]:
  """Actions that carry a TCP at pose (pos, quat) around the hinge, one per entry of `angles` (turns from now).

  Each macro step moves the TCP along the straight chord between arc points, so keep the steps small
  enough that the chord's sag (radius x (1 - cos(step / 2))) stays within a centimetre or so.
  """
  return [action(swing_point(frame, pos, a), open_fraction, quat=swing_quat(frame, quat, a)) for a in angles]


def facing_pose(rng, low, high, max_yaw: float, z: float):
  """A fixture pose: xy uniform in the box [low, high], turned to face the arm's base (its -x side
  towards the robot) and jittered by up to +-max_yaw. Returns (pos (3,), quat (4,), yaw ())."""
  rng_xy, rng_yaw = jax.random.split(rng)
  xy = jax.random.uniform(rng_xy, (2,), minval=jnp.asarray(low, jnp.float32), maxval=jnp.asarray(high, jnp.float32))
  facing = jnp.arctan2(xy[1] - ROBOT_BASE[1], xy[0] - ROBOT_BASE[0])
  yaw = facing + jax.random.uniform(rng_yaw, (), minval=-max_yaw, maxval=max_yaw)
  return jnp.append(xy, z), transforms.yaw_quat(yaw), yaw
