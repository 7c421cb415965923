"""Robot model, IK and MJX-vs-C physics agreement."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_instruct.sim import ik, robot, scene, transforms
from mjx_instruct.sim.collision_groups import collision_attrs

CONFIGS = [robot.HOME_QPOS, np.zeros(7), np.array([0.3, -0.5, 0.7, -2.0, 0.4, 1.5, -0.6]),
           np.array([-1.2, 0.8, -0.4, -1.1, 1.9, 0.3, 2.2])]


@pytest.fixture(scope="module")
def base_scene():
  cube = (f'<body name="cube" pos="0.25 0.1 {scene.TABLE_Z + 0.1}"><freejoint/>'
          f'<geom type="box" size="0.025 0.025 0.025" mass="0.125" {collision_attrs("object")}/></body>')
  return scene.build_scene(scene.SceneObjects(worldbody=cube))


@pytest.mark.parametrize("q", CONFIGS)
def test_forward_kinematics_matches_published_dh_model(base_scene, q):
  m = base_scene.mj_model
  d = mujoco.MjData(m)
  d.qpos[:7] = q
  mujoco.mj_kinematics(m, d)
  expected = robot.dh_tcp_pose(q)
  tcp = base_scene.ids.tcp_site
  np.testing.assert_allclose(d.site_xpos[tcp] - scene.ROBOT_BASE, expected[:3, 3], atol=1e-6)
  np.testing.assert_allclose(d.site_xmat[tcp].reshape(3, 3), expected[:3, :3], atol=1e-6)


def test_joint_limits_and_only_gripper_collides(base_scene):
  m = base_scene.mj_model
  for i, name in enumerate(robot.ARM_JOINTS):
    np.testing.assert_allclose(m.jnt_range[m.joint(name).id], [robot.JOINT_LOWER[i], robot.JOINT_UPPER[i]])
  arm_bodies = {m.body(f"link{i}").id for i in range(8)}
  colliding = [m.geom(g).name for g in range(m.ngeom) if m.geom_bodyid[g] in arm_bodies and m.geom_contype[g]]
  assert colliding == []
  assert {"palm", "finger_left_pad", "finger_right_pad"} <= {
      m.geom(g).name for g in range(m.ngeom) if m.geom_contype[g] & 2}


@pytest.mark.parametrize("q", CONFIGS)
def test_ik_kinematics_match_mujoco(base_scene, q):
  """IK's closed-form TCP pose and Jacobian are MuJoCo's (mj_kinematics, mj_jac) for the scene's arm."""
  m, ids = base_scene.mj_model, base_scene.ids
  d = mujoco.MjData(m)
  d.qpos[:7] = q
  mujoco.mj_kinematics(m, d)
  mujoco.mj_comPos(m, d)
  jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
  mujoco.mj_jac(m, d, jacp, jacr, d.site_xpos[ids.tcp_site], ids.hand_body)
  pos, quat, jac = jax.jit(ik.ArmIK.create(scene.ROBOT_BASE).pose_and_jacobian)(jnp.asarray(q, jnp.float32))
  np.testing.assert_allclose(np.asarray(pos), d.site_xpos[ids.tcp_site], atol=1e-5)
  assert abs(np.dot(np.asarray(quat), d.xquat[ids.hand_body])) > 1 - 1e-6  # same rotation (q and -q are)
  np.testing.assert_allclose(np.asarray(jac), np.concatenate([jacp, jacr])[:, ids.arm_dof], atol=1e-5)


def test_spd_solve_matches_numpy():
  rng = np.random.default_rng(1)
  jac = rng.normal(size=(6, 7))
  a = jac @ jac.T + 0.02**2 * np.eye(6)
  b = rng.normal(size=(6, 3))
  x = ik.spd_solve(jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32))
  np.testing.assert_allclose(np.asarray(x), np.linalg.solve(a, b), rtol=1e-3, atol=1e-4)


def test_ik_reaches_reachable_targets():
  """Targets from the FK of random in-limit configurations are reachable by construction."""
  arm = ik.ArmIK.create(scene.ROBOT_BASE)
  rng = np.random.default_rng(0)
  lo, hi = robot.JOINT_LOWER + 0.3, robot.JOINT_UPPER - 0.3
  q_true = rng.uniform(lo, hi, (512, 7)).astype(np.float32)
  pos, quat = jax.jit(jax.vmap(arm.tcp_pose))(jnp.asarray(q_true))
  # Keep poses in front of the robot above the table: the workspace tasks use.
  keep = np.flatnonzero((np.asarray(pos[:, 2]) > scene.TABLE_Z + 0.05) & (np.asarray(pos[:, 0]) > 0.0))[:16]
  assert len(keep) == 16
  start = jnp.broadcast_to(jnp.asarray(robot.HOME_QPOS, jnp.float32), (len(keep), 7))
  q, pos_err, rot_err = jax.jit(jax.vmap(arm.solve_multistart))(start, pos[keep], quat[keep])
  reached_pos, reached_quat = jax.vmap(arm.tcp_pose)(q)
  assert float(jnp.max(jnp.linalg.norm(reached_pos - pos[keep], axis=-1))) < 0.005
  assert float(jnp.max(transforms.angle_between(reached_quat, quat[keep]))) < np.radians(3)
  assert float(jnp.max(pos_err)) < 0.005 and float(jnp.max(rot_err)) < np.radians(3)


def test_ik_never_raises_on_unreachable_target():
  arm = ik.ArmIK.create(scene.ROBOT_BASE)
  q, pos_err, _ = jax.jit(arm.solve)(jnp.asarray(robot.HOME_QPOS, jnp.float32),
                                     jnp.array([3.0, 0.0, 1.0]), jnp.array([0.0, 1.0, 0.0, 0.0]))
  assert np.all(np.isfinite(np.asarray(q))) and float(pos_err) > 1.0
  assert np.all(np.asarray(q) >= robot.JOINT_LOWER - 1e-6) and np.all(np.asarray(q) <= robot.JOINT_UPPER + 1e-6)


def test_mjx_rollout_agrees_with_c_mujoco(base_scene):
  """Servo-driven arm plus a cube falling on the table: MJX (float32) tracks C MuJoCo for 300 steps."""
  m = base_scene.mj_model
  target = np.array([0.2, 0.3, 0.1, -1.5, 0.2, 1.6, 0.5])
  d = mujoco.MjData(m)
  d.qpos[:] = base_scene.home_qpos
  d.ctrl[:7] = target
  d.ctrl[7:9] = 0.02
  dx = mjx.put_data(m, d)
  for _ in range(300):
    mujoco.mj_step(m, d)

  def run(dx):
    return jax.lax.fori_loop(0, 300, lambda _, dx: mjx.step(base_scene.mjx_model, dx), dx)

  dx = jax.jit(run)(dx)
  # Arm joints: 0.01 rad (float32 vs float64 through a torque-saturated transient); fingers and cube: 2 mm.
  np.testing.assert_allclose(np.asarray(dx.qpos[:7]), d.qpos[:7], atol=1e-2)
  np.testing.assert_allclose(np.asarray(dx.qpos[7:9]), d.qpos[7:9], atol=2e-3)
  cube = m.body("cube").id
  np.testing.assert_allclose(np.asarray(dx.xpos[cube]), d.xpos[cube], atol=2e-3)
  assert abs(d.xpos[cube][2] - (scene.TABLE_Z + 0.025)) < 2e-3  # it landed on the table in both


def test_yaw_frames_round_trip_and_match_mujoco():
  """from_yaw_frame agrees with MuJoCo's body placement of a yawed child, and to_yaw_frame inverts it."""
  origin, yaw, local = np.array([0.3, -0.1, 0.76]), 0.7, np.array([[0.05, 0.02, 0.01], [-0.1, 0.0, 0.2]])
  world = np.asarray(transforms.from_yaw_frame(jnp.asarray(origin), yaw, jnp.asarray(local)))
  quat = np.zeros(4)
  mujoco.mju_axisAngle2Quat(quat, np.array([0.0, 0.0, 1.0]), yaw)
  for point, expected in zip(local, world):
    rotated = np.zeros(3)
    mujoco.mju_rotVecQuat(rotated, point, quat)
    np.testing.assert_allclose(origin + rotated, expected, atol=1e-6)
  np.testing.assert_allclose(transforms.to_yaw_frame(jnp.asarray(origin), yaw, jnp.asarray(world)), local, atol=1e-6)
