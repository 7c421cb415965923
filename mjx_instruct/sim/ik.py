"""Damped-least-squares inverse kinematics for the arm, on closed-form kinematics.

Forward kinematics and the geometric Jacobian come straight from the arm's DH chain (the same
numbers the MJCF is written from, see robot.py) as a dozen quaternion products, instead of an
MJX kinematics pass: MJX walks its body tree level by level, which made each IK solve cost as
much XLA compile time as a physics step. tests/test_robot.py checks both against MuJoCo
(`mj_kinematics`, `mj_jac`) on random configurations.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim import robot, transforms


@dataclasses.dataclass(frozen=True)
class IKConfig:
  iterations: int = 40          # DLS iterations per solve
  damping: float = 0.02         # lambda in J^T (J J^T + lambda^2 I)^-1
  max_joint_step: float = 0.25  # rad per iteration, keeps the linearisation honest
  posture_gain: float = 0.02    # null-space pull towards the home posture (avoids odd elbows)
  rotation_weight: float = 0.5  # metres of position error worth one radian of rotation error


def spd_solve(a: jax.Array, b: jax.Array) -> jax.Array:
  """x with a x = b, for a small symmetric positive-definite a (n, n) and b (n, m).

  Gauss-Jordan elimination, which needs no pivoting on SPD matrices, in n rounds of array ops.
  `jnp.linalg.solve` would call a batched LAPACK kernel under vmap, and jaxlib 0.10's CPU kernels
  can deadlock XLA's thread pool (README, "Hang on CPU with jaxlib 0.10.x").
  """
  n = a.shape[0]
  m = jnp.concatenate([a, b], axis=1)
  for k in range(n):
    pivot_row = m[k] / m[k, k]
    m = (m - m[:, k:k + 1] * pivot_row[None]).at[k].set(pivot_row)
  return m[:, n:]


def _about(axis: int, angle) -> jax.Array:
  """Unit quaternion (4,) of a rotation by `angle` about coordinate axis 0 (x) or 2 (z)."""
  half = 0.5 * angle
  zero = jnp.zeros_like(half)
  parts = [jnp.cos(half), zero, zero, zero]
  parts[1 + axis] = jnp.sin(half)
  return jnp.stack(parts)


@dataclasses.dataclass(frozen=True, eq=False)
class ArmIK:
  base_pos: tuple[float, float, float]
  config: IKConfig

  @classmethod
  def create(cls, base_pos, config: IKConfig = IKConfig()) -> "ArmIK":
    return cls(base_pos=tuple(float(x) for x in base_pos), config=config)

  def chain(self, q: jax.Array):
    """World joint anchors (7, 3), joint axes (7, 3), TCP position (3,) and hand quaternion (4,) for q (7,)."""
    pos = jnp.asarray(self.base_pos, q.dtype)
    quat = jnp.array([1.0, 0.0, 0.0, 0.0], q.dtype)
    anchors, axes = [], []
    for i, (a, d, alpha) in enumerate(robot.DH_PARAMS):
      link = _about(0, jnp.asarray(alpha, q.dtype))
      pos = pos + transforms.quat_rotate(quat, transforms.quat_rotate(link, jnp.array([a, 0.0, d], q.dtype)))
      quat = transforms.quat_mul(transforms.quat_mul(quat, link), _about(2, q[i]))
      anchors.append(pos)
      axes.append(transforms.quat_rotate(quat, jnp.array([0.0, 0.0, 1.0], q.dtype)))
    hand_pos = pos + transforms.quat_rotate(quat, jnp.array([0.0, 0.0, robot.FLANGE_D], q.dtype))
    hand_quat = transforms.quat_mul(quat, _about(2, jnp.asarray(robot.HAND_YAW, q.dtype)))
    tcp_pos = hand_pos + transforms.quat_rotate(hand_quat, jnp.array([0.0, 0.0, robot.TCP_OFFSET], q.dtype))
    return jnp.stack(anchors), jnp.stack(axes), tcp_pos, hand_quat

  def tcp_pose(self, q: jax.Array) -> tuple[jax.Array, jax.Array]:
    """World TCP position (3,) and hand quaternion (4,) for arm joints q (7,)."""
    _, _, pos, quat = self.chain(q)
    return pos, quat

  def pose_and_jacobian(self, q: jax.Array):
    """TCP position (3,), hand quaternion (4,) and the geometric Jacobian (6, 7): rows of linear then
    angular velocity per joint rate."""
    anchors, axes, tcp_pos, hand_quat = self.chain(q)
    return tcp_pos, hand_quat, jnp.concatenate([jnp.cross(axes, tcp_pos - anchors).T, axes.T], axis=0)

  def solve(self, q_init, target_pos, target_quat):
    """Joint angles (7,) reaching the TCP pose, and the remaining position (m) / rotation (rad) errors.

    Never raises: an unreachable target returns the closest configuration found, which the
    caller flags through the returned errors.
    """
    cfg = self.config
    lower, upper = jnp.asarray(robot.JOINT_LOWER), jnp.asarray(robot.JOINT_UPPER)
    home = jnp.asarray(robot.HOME_QPOS)
    weights = jnp.array([1.0, 1.0, 1.0, cfg.rotation_weight, cfg.rotation_weight, cfg.rotation_weight])

    def errors(pos, quat):
      return target_pos - pos, transforms.rotation_error(target_quat, quat)

    def iteration(q, _):
      pos, quat, jac = self.pose_and_jacobian(q)
      pos_err, rot_err = errors(pos, quat)
      jac = jac * weights[:, None]                                                 # (6, 7)
      err = jnp.concatenate([pos_err, rot_err]) * weights
      jjt = jac @ jac.T + cfg.damping**2 * jnp.eye(6)
      pinv = jac.T @ spd_solve(jjt, jnp.eye(6))                                  # (7, 6)
      dq = pinv @ err + (jnp.eye(7) - pinv @ jac) @ (cfg.posture_gain * (home - q))
      dq = dq * jnp.minimum(1.0, cfg.max_joint_step / (jnp.max(jnp.abs(dq)) + 1e-9))
      return jnp.clip(q + dq, lower, upper), None

    q, _ = jax.lax.scan(iteration, q_init, None, length=cfg.iterations)
    pos_err, rot_err = errors(*self.tcp_pose(q))
    return q, jnp.linalg.norm(pos_err), jnp.linalg.norm(rot_err)

  def solve_multistart(self, q_now, target_pos, target_quat):
    """Like `solve`, from q_now and from SEED_POSTURES; keeps the best, preferring q_now's basin.

    DLS is local: from one start it can stall at joint limits (e.g. top-down to a horizontal
    approach). A handful of starts costs little next to the physics substeps of a macro step.
    """
    seeds = jnp.concatenate([q_now[None], jnp.asarray(SEED_POSTURES, q_now.dtype)], axis=0)
    qs, pos_err, rot_err = jax.vmap(self.solve, in_axes=(0, None, None))(seeds, target_pos, target_quat)
    cost = pos_err + self.config.rotation_weight * rot_err
    # Ties (all converged) go to the solution nearest the current configuration.
    cost = cost + 1e-3 * jnp.linalg.norm(qs - q_now, axis=-1)
    best = jnp.argmin(cost)
    return qs[best], pos_err[best], rot_err[best]


# Start postures for multi-start IK: the home pose, a forward horizontal reach, a folded
# horizontal reach, and a low top-down reach.
SEED_POSTURES = np.array([
    robot.HOME_QPOS,
    [0.0, 0.3, 0.0, -1.6, 0.0, 1.9, -0.785],
    [0.0, -0.5, 0.0, -2.6, 0.0, 2.1, -0.785],
    [0.0, 0.6, 0.0, -1.9, 0.0, 2.5, 0.785],
])
