"""Macro-step execution: a target gripper pose + open/close becomes physics substeps.

One macro step = (1) IK for a few poses along the straight Cartesian segment from the current
TCP pose to the target (warm-started one after the other), (2) joint-space interpolation through
them with a minimum-jerk time profile, tracked by the arm's position servos, then a short
settle, (3) the gripper command. Closing attaches the graspable part that sits between the
fingers (a hand-part weld switched on with the current relative pose); opening releases it.
Every shape is fixed, so the whole thing vmaps over environments and scans over macro steps.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from mujoco import mjx

from mjx_instruct.sim import ik, robot, transforms
from mjx_instruct.sim.scene import ROBOT_BASE, Scene

ACTION_SIZE = 8  # [x, y, z, qw, qx, qy, qz, gripper_open]
GRASP_REGION_HALF = np.array([0.03, 0.045, 0.035], np.float32)  # hand-frame box between the finger pads
GRASP_REGION_CENTER_Z = 0.09                          # metres along the hand's approach axis
FINGER_BLOCKED = 0.002                                # a finger stopped this far open holds something


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
  move_substeps: int = 120       # 0.6 s at 5 ms: joint speeds stay near the real Panda's ~2 rad/s
  settle_substeps: int = 20
  gripper_substeps: int = 25
  cartesian_waypoints: int = 4   # IK solves along the straight segment to the target
  ik_config: ik.IKConfig = ik.IKConfig()
  reach_tolerance_m: float = 0.005
  reach_tolerance_rad: float = 0.0524  # 3 degrees

  @property
  def substeps(self) -> int:
    return self.move_substeps + self.settle_substeps + self.gripper_substeps


@struct.dataclass
class GripperState:
  command: jax.Array   # () commanded opening fraction in [0, 1]; >= 0.5 counts as open
  attached: jax.Array  # () int32 index of the attached graspable part, -1 for none
  relpose: jax.Array   # (G, 7) pose of each graspable body in the hand frame, used by its weld


@struct.dataclass
class MacroInfo:
  ik_position_error: jax.Array  # () metres left by IK at the target
  ik_rotation_error: jax.Array  # () radians
  reachable: jax.Array          # () bool: IK met the tolerances


@struct.dataclass
class SubstepTrace:
  """The arm after each physics substep of a macro step (leaves gain a leading substep axis)."""
  arm_qpos: jax.Array      # (7,)
  arm_qvel: jax.Array      # (7,) rad/s
  tcp_pos: jax.Array       # (3,)
  tcp_quat: jax.Array      # (4,) hand quaternion (w, x, y, z)
  gripper_open: jax.Array  # () bool: the commanded finger opening counts as open


def min_jerk(tau):
  return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


@dataclasses.dataclass(frozen=True, eq=False)
class ArmController:
  scene: Scene
  arm_ik: ik.ArmIK
  config: ControllerConfig

  @classmethod
  def create(cls, scene: Scene, config: ControllerConfig = ControllerConfig()) -> "ArmController":
    return cls(scene=scene, arm_ik=ik.ArmIK.create(ROBOT_BASE, config.ik_config), config=config)

  @property
  def num_graspables(self) -> int:
    return len(self.scene.ids.grasp_bodies)

  def initial_gripper(self) -> GripperState:
    return GripperState(command=jnp.float32(1.0), attached=jnp.int32(-1),
                        relpose=jnp.tile(jnp.array([0, 0, 0, 1, 0, 0, 0], jnp.float32), (self.num_graspables, 1)))

  def tcp_pose(self, d: mjx.Data) -> tuple[jax.Array, jax.Array]:
    ids = self.scene.ids
    return d.site_xpos[ids.tcp_site], d.xquat[ids.hand_body]

  def plan(self, d: mjx.Data, target_pos, target_quat):
    """Joint waypoints (W+1, 7) from the current arm configuration to the target, and IK info.

    The target is solved first (multi-start); the intermediate Cartesian poses are then solved
    from the joint-space interpolation towards it, so the whole path stays in one IK branch.
    """
    ids, cfg = self.scene.ids, self.config
    q_now = d.qpos[ids.arm_qpos]
    pos_now, quat_now = self.tcp_pose(d)
    target_quat = jnp.where(jnp.dot(target_quat, quat_now) < 0, -target_quat, target_quat)
    q_goal, pos_err, rot_err = self.arm_ik.solve_multistart(q_now, target_pos, target_quat)
    fractions = jnp.arange(1, cfg.cartesian_waypoints) / cfg.cartesian_waypoints

    def solve(s):
      pos = pos_now + s * (target_pos - pos_now)
      quat = transforms.quat_normalize(quat_now + s * (target_quat - quat_now))  # nlerp
      q, _, _ = self.arm_ik.solve(q_now + s * (q_goal - q_now), pos, quat)
      return q

    qs = jax.vmap(solve)(fractions)
    info = MacroInfo(ik_position_error=pos_err, ik_rotation_error=rot_err,
                     reachable=(pos_err < cfg.reach_tolerance_m) & (rot_err < cfg.reach_tolerance_rad))
    return jnp.concatenate([q_now[None], qs, q_goal[None]], axis=0), info

  def _servo_targets(self, waypoints):
    """(move + settle, 7) position-servo commands through the waypoints on a minimum-jerk clock.

    MuJoCo's position servo is kp (u - q) - kv qdot: its damping brakes any motion. Adding
    (kv / kp) qdot_ref to the command turns it into PD tracking of the reference velocity, so a
    fast, torque-limited wrist still arrives on time.
    """
    cfg = self.config
    dt = self.scene.mj_model.opt.timestep
    steps = jnp.arange(1, cfg.move_substeps + cfg.settle_substeps + 1)
    progress = min_jerk(jnp.clip(steps / cfg.move_substeps, 0.0, 1.0)) * cfg.cartesian_waypoints
    segment = jnp.clip(jnp.floor(progress).astype(jnp.int32), 0, cfg.cartesian_waypoints - 1)
    frac = (progress - segment)[:, None]
    q_ref = waypoints[segment] * (1 - frac) + waypoints[segment + 1] * frac
    qdot_ref = jnp.diff(q_ref, axis=0, prepend=waypoints[:1]) / dt
    return q_ref + self._damping_over_stiffness * qdot_ref

  @property
  def _damping_over_stiffness(self) -> jax.Array:
    m, ids = self.scene.mj_model, self.scene.ids
    return jnp.asarray(-m.actuator_biasprm[ids.arm_ctrl, 2] / m.actuator_gainprm[ids.arm_ctrl, 0])

  def _physics(self, mx: mjx.Model, d: mjx.Data, arm_targets, finger_targets, weld_active, record: bool = False):
    """Steps physics once per row of the (S, 7) arm targets, (S,) finger targets and (S, G) weld switches.

    Returns the final data, and with `record` a SubstepTrace of the S substeps (else None).
    """
    ids = self.scene.ids

    def substep(d, inputs):
      q_ref, finger, active = inputs
      ctrl = d.ctrl.at[ids.arm_ctrl].set(q_ref).at[ids.finger_ctrl].set(finger)
      d = d.replace(ctrl=ctrl)
      if self.num_graspables:
        d = d.replace(eq_active=d.eq_active.at[ids.grasp_welds].set(active))
      d = mjx.step(mx, d)
      if not record:
        return d, None
      pos, quat = self.tcp_pose(d)
      return d, SubstepTrace(arm_qpos=d.qpos[ids.arm_qpos], arm_qvel=d.qvel[ids.arm_dof], tcp_pos=pos,
                             tcp_quat=quat, gripper_open=finger >= 0.5 * robot.FINGER_MAX)

    return jax.lax.scan(substep, d, (arm_targets, finger_targets, weld_active))

  def _with_weld_poses(self, mx: mjx.Model, gripper: GripperState) -> mjx.Model:
    if not self.num_graspables:
      return mx
    # Weld data layout: anchor(3), relative position(3), relative quaternion(4), torque scale(1).
    eq_data = mx.eq_data.at[self.scene.ids.grasp_welds, 3:10].set(gripper.relpose)
    return mx.replace(eq_data=eq_data)

  def _attach(self, d: mjx.Data, gripper: GripperState) -> GripperState:
    """After closing: attach the part whose grasp site is between the finger pads, if any."""
    ids = self.scene.ids
    hand_pos, hand_quat = d.xpos[ids.hand_body], d.xquat[ids.hand_body]
    site_local = transforms.quat_rotate(transforms.quat_conj(hand_quat), d.site_xpos[ids.grasp_sites] - hand_pos)
    center = jnp.array([0.0, 0.0, GRASP_REGION_CENTER_Z])
    inside = jnp.all(jnp.abs(site_local - center) <= GRASP_REGION_HALF, axis=-1)
    fingers_blocked = jnp.min(d.qpos[ids.finger_qpos]) > FINGER_BLOCKED
    distance = jnp.where(inside, jnp.linalg.norm(site_local - center, axis=-1), jnp.inf)
    candidate = jnp.where(jnp.any(inside) & fingers_blocked, jnp.argmin(distance), -1).astype(jnp.int32)
    body_pos, body_quat = d.xpos[ids.grasp_bodies], d.xquat[ids.grasp_bodies]
    relpose = jnp.concatenate([
        transforms.quat_rotate(transforms.quat_conj(hand_quat), body_pos - hand_pos),
        transforms.quat_mul(transforms.quat_conj(hand_quat)[None], body_quat)], axis=-1)
    attached = jnp.where(gripper.attached >= 0, gripper.attached, candidate)
    relpose = jnp.where((gripper.attached < 0) & (jnp.arange(self.num_graspables) == candidate)[:, None],
                        relpose, gripper.relpose)
    return gripper.replace(attached=attached, relpose=relpose)

  def execute(self, mx: mjx.Model, d: mjx.Data, gripper: GripperState, action):
    """Runs one macro step. `action` (8,) = position, unit quaternion (w, x, y, z), gripper open in [0, 1].

    The caller is responsible for replacing non-finite actions; this function never raises.
    Returns (data, gripper state, MacroInfo).
    """
    d, gripper, info, _ = self._execute(mx, d, gripper, action, record=False)
    return d, gripper, info

  def execute_recorded(self, mx: mjx.Model, d: mjx.Data, gripper: GripperState, action):
    """`execute` that also returns the dense SubstepTrace (leaves (substeps, ...)), e.g. for keyframe discovery."""
    return self._execute(mx, d, gripper, action, record=True)

  def _execute(self, mx: mjx.Model, d: mjx.Data, gripper: GripperState, action, record: bool):
    cfg = self.config
    target_pos, target_quat = action[:3], transforms.quat_normalize(action[3:7])
    opening = jnp.clip(action[7], 0.0, 1.0)
    waypoints, info = self.plan(d, target_pos, target_quat)
    wants_open = opening >= 0.5
    # Moving keeps the previous gripper command and grasp; then the gripper acts. Opening
    # releases the part at once; closing attaches after the fingers have closed.
    attached_during_grip = jnp.where(wants_open, -1, gripper.attached).astype(jnp.int32)
    move = cfg.move_substeps + cfg.settle_substeps
    grip = cfg.gripper_substeps
    arm_targets = jnp.concatenate(
        [self._servo_targets(waypoints), jnp.broadcast_to(waypoints[-1], (grip, 7))], axis=0)
    finger_targets = jnp.concatenate([jnp.full((move,), gripper.command), jnp.full((grip,), opening)]) * robot.FINGER_MAX
    part = jnp.arange(self.num_graspables)
    weld_active = jnp.concatenate([
        jnp.broadcast_to(part == gripper.attached, (move, self.num_graspables)),
        jnp.broadcast_to(part == attached_during_grip, (grip, self.num_graspables))], axis=0)
    d, trace = self._physics(self._with_weld_poses(mx, gripper), d, arm_targets, finger_targets, weld_active, record)

    gripper = gripper.replace(command=opening, attached=attached_during_grip)
    if self.num_graspables:
      gripper = jax.lax.cond(wants_open, lambda g: g, lambda g: self._attach(d, g), gripper)
      d = d.replace(eq_active=d.eq_active.at[self.scene.ids.grasp_welds].set(part == gripper.attached))
    return d, gripper, info, trace
