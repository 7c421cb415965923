"""Damped-least-squares inverse kinematics for the arm, on `mjx.jac`.

IK runs on an arm-only MJX model (same MJCF as the scene's robot, same base pose), so every
iteration costs a 10-body kinematics pass whatever objects a task adds.
"""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_instruct.sim import robot, transforms


@dataclasses.dataclass(frozen=True)
class IKConfig:
  iterations: int = 40          # DLS iterations per solve
  damping: float = 0.02         # lambda in J^T (J J^T + lambda^2 I)^-1
  max_joint_step: float = 0.25  # rad per iteration, keeps the linearisation honest
  posture_gain: float = 0.02    # null-space pull towards the home posture (avoids odd elbows)
  rotation_weight: float = 0.5  # metres of position error worth one radian of rotation error


@dataclasses.dataclass(frozen=True, eq=False)
class ArmIK:
  model: mjx.Model
  hand_body: int
  tcp_site: int
  config: IKConfig

  @classmethod
  def create(cls, base_pos, config: IKConfig = IKConfig()) -> "ArmIK":
    arm = robot.robot_xml(base_pos)
    m = mujoco.MjModel.from_xml_string(
        f"<mujoco><worldbody>{arm.worldbody}</worldbody></mujoco>")
    return cls(model=mjx.put_model(m), hand_body=m.body(robot.HAND_BODY).id,
               tcp_site=m.site(robot.TCP_SITE).id, config=config)

  def tcp_pose(self, q: jax.Array) -> tuple[jax.Array, jax.Array]:
    """World TCP position (3,) and quaternion (4,) for arm joints q (7,)."""
    d = self._kinematics(q)
    return d.site_xpos[self.tcp_site], d.xquat[self.hand_body]

  def _kinematics(self, q):
    d = mjx.make_data(self.model)
    d = d.replace(qpos=d.qpos.at[:7].set(q))
    d = mjx.kinematics(self.model, d)
    return mjx.com_pos(self.model, d)

  def solve(self, q_init, target_pos, target_quat):
    """Joint angles (7,) reaching the TCP pose, and the remaining position (m) / rotation (rad) errors.

    Never raises: an unreachable target returns the closest configuration found, which the
    caller flags through the returned errors.
    """
    cfg = self.config
    lower, upper = jnp.asarray(robot.JOINT_LOWER), jnp.asarray(robot.JOINT_UPPER)
    home = jnp.asarray(robot.HOME_QPOS)
    weights = jnp.array([1.0, 1.0, 1.0, cfg.rotation_weight, cfg.rotation_weight, cfg.rotation_weight])

    def errors(d):
      pos_err = target_pos - d.site_xpos[self.tcp_site]
      rot_err = transforms.rotation_error(target_quat, d.xquat[self.hand_body])
      return pos_err, rot_err

    def iteration(q, _):
      d = self._kinematics(q)
      pos_err, rot_err = errors(d)
      jacp, jacr = mjx.jac(self.model, d, d.site_xpos[self.tcp_site], self.hand_body)
      jac = jnp.concatenate([jacp[:7].T, jacr[:7].T], axis=0) * weights[:, None]   # (6, 7)
      err = jnp.concatenate([pos_err, rot_err]) * weights
      jjt = jac @ jac.T + cfg.damping**2 * jnp.eye(6)
      pinv = jac.T @ jnp.linalg.solve(jjt, jnp.eye(6))                          # (7, 6)
      dq = pinv @ err + (jnp.eye(7) - pinv @ jac) @ (cfg.posture_gain * (home - q))
      dq = dq * jnp.minimum(1.0, cfg.max_joint_step / (jnp.max(jnp.abs(dq)) + 1e-9))
      return jnp.clip(q + dq, lower, upper), None

    q, _ = jax.lax.scan(iteration, q_init, None, length=cfg.iterations)
    pos_err, rot_err = errors(self._kinematics(q))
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
