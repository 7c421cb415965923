"""Rigid-body helpers in JAX. Quaternions are scalar-first (w, x, y, z), as in MuJoCo."""

import jax.numpy as jnp


def quat_mul(a, b):
  """Hamilton product a * b of [..., 4] quaternions."""
  aw, ax, ay, az = jnp.moveaxis(a, -1, 0)
  bw, bx, by, bz = jnp.moveaxis(b, -1, 0)
  return jnp.stack([
      aw * bw - ax * bx - ay * by - az * bz,
      aw * bx + ax * bw + ay * bz - az * by,
      aw * by - ax * bz + ay * bw + az * bx,
      aw * bz + ax * by - ay * bx + az * bw,
  ], axis=-1)


def quat_conj(q):
  return q * jnp.array([1.0, -1.0, -1.0, -1.0], dtype=q.dtype)


def quat_normalize(q):
  return q / jnp.maximum(jnp.linalg.norm(q, axis=-1, keepdims=True), 1e-9)


def quat_rotate(q, v):
  """Rotates [..., 3] vectors v by unit quaternions q."""
  w, xyz = q[..., :1], q[..., 1:]
  t = 2.0 * jnp.cross(xyz, v)
  return v + w * t + jnp.cross(xyz, t)


def quat_from_axis_angle(axis, angle):
  axis = jnp.asarray(axis, dtype=jnp.float32)
  half = 0.5 * jnp.asarray(angle, dtype=jnp.float32)
  return jnp.concatenate([jnp.cos(half)[..., None], jnp.sin(half)[..., None] * axis], -1)


def yaw_quat(yaw):
  """Rotation about world z by `yaw` radians; yaw may be batched."""
  return quat_from_axis_angle(jnp.array([0.0, 0.0, 1.0]), yaw)


def from_yaw_frame(origin, yaw, local):
  """World points of [..., 3] `local` points given in a frame at `origin` turned by `yaw` about z
  (a fixture placed with a random yaw)."""
  return origin + quat_rotate(yaw_quat(yaw), local)


def to_yaw_frame(origin, yaw, point):
  """The inverse of from_yaw_frame: [..., 3] world points in the frame at `origin` turned by `yaw`."""
  return quat_rotate(yaw_quat(-yaw), point - origin)


def rotation_error(q_target, q_current):
  """Axis-angle vector (3,) that rotates q_current onto q_target, shortest way round."""
  q_err = quat_mul(q_target, quat_conj(q_current))
  q_err = jnp.where(q_err[..., :1] < 0, -q_err, q_err)
  sin_half = jnp.linalg.norm(q_err[..., 1:], axis=-1, keepdims=True)
  angle = 2.0 * jnp.arctan2(sin_half, q_err[..., :1])
  return q_err[..., 1:] * jnp.where(sin_half > 1e-9, angle / jnp.maximum(sin_half, 1e-9), 2.0)


def angle_between(q_a, q_b):
  """Geodesic angle (radians) between unit quaternions, sign-invariant."""
  dot = jnp.abs(jnp.sum(q_a * q_b, axis=-1))
  return 2.0 * jnp.arccos(jnp.clip(dot, 0.0, 1.0))
