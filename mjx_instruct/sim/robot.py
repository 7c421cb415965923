"""A Franka-Panda-like 7-DoF arm with a parallel-jaw gripper, written in MJCF from primitives.

Kinematics follow the published Franka model (modified DH, Craig convention): for joint i,
T_i = Rx(alpha_i) Tx(a_i) Rz(q_i) Tz(d_i), so body i sits at Rx(alpha_i) (a_i, 0, d_i) in its
parent with orientation Rx(alpha_i) and a hinge about its local z. The hand is mounted 0.107 m
past joint 7, rotated -pi/4 about z; the tool centre point (TCP, site "tcp") lies 0.1034 m
further along the hand's z axis, between the finger pads. Fingers slide 0-0.04 m each.

Arm links are visual only (contype 0) so MJX reserves no contacts for them; the palm and
the finger pads collide. Links carry `gravcomp` so the position servos only fight inertia,
which is what the real Panda's torque controller does with its gravity model.
"""

import dataclasses

import numpy as np

from mjx_instruct.sim.collision_groups import collision_attrs

# (a, d, alpha) per joint, then the flange. Metres / radians.
DH_PARAMS = np.array([
    [0.0, 0.333, 0.0],
    [0.0, 0.0, -np.pi / 2],
    [0.0, 0.316, np.pi / 2],
    [0.0825, 0.0, np.pi / 2],
    [-0.0825, 0.384, -np.pi / 2],
    [0.0, 0.0, np.pi / 2],
    [0.088, 0.0, np.pi / 2],
])
FLANGE_D = 0.107
HAND_YAW = -np.pi / 4
TCP_OFFSET = 0.1034
JOINT_LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
JOINT_UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
TORQUE_LIMIT = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])  # the real Panda's
# Our servos may use SERVO_TORQUE_SCALE times the real limits: a macro step moves in 0.6 s what
# the real arm (about 2 rad/s per joint) would take up to 1.5 s for, and simulated time is our budget.
SERVO_TORQUE_SCALE = 10.0
FINGER_MAX = 0.04
# RLBench's stored start pose: gripper pointing down, open.
HOME_QPOS = np.array([0.0, 0.175, 0.0, -0.873, 0.0, 1.222, 0.785])

ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("finger_left", "finger_right")
HAND_BODY = "hand"
TCP_SITE = "tcp"
WRIST_CAMERA = "wrist"

_LINK_MASS = (4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74)
_KP = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0)
_KV = (450.0, 450.0, 350.0, 350.0, 200.0, 200.0, 200.0)
_LINK_RGBA = "0.92 0.92 0.95 1"
_JOINT_RGBA = "0.25 0.25 0.28 1"


def _rx_quat(alpha: float) -> np.ndarray:
  return np.array([np.cos(alpha / 2), np.sin(alpha / 2), 0.0, 0.0])


def _rx(alpha: float) -> np.ndarray:
  c, s = np.cos(alpha), np.sin(alpha)
  return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rz(theta: float) -> np.ndarray:
  c, s = np.cos(theta), np.sin(theta)
  return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _fmt(v) -> str:
  return " ".join(f"{x:.9g}" for x in np.asarray(v, dtype=np.float64).ravel())


def dh_tcp_pose(q: np.ndarray) -> np.ndarray:
  """Reference forward kinematics: 4x4 pose of the TCP in the arm-base frame, straight from the DH table."""
  pose = np.eye(4)
  for (a, d, alpha), qi in zip(DH_PARAMS, q):
    step = np.eye(4)
    step[:3, :3] = _rx(alpha) @ _rz(qi)
    step[:3, 3] = _rx(alpha) @ np.array([a, 0.0, 0.0]) + _rx(alpha) @ _rz(qi) @ np.array([0.0, 0.0, d])
    pose = pose @ step
  flange = np.eye(4)
  flange[:3, :3] = _rz(HAND_YAW)
  flange[:3, 3] = [0.0, 0.0, FLANGE_D]
  tcp = np.eye(4)
  tcp[:3, 3] = [0.0, 0.0, TCP_OFFSET]
  return pose @ flange @ tcp


@dataclasses.dataclass(frozen=True)
class RobotXML:
  """MJCF fragments of the robot, to be spliced into a scene."""
  worldbody: str
  actuators: str


def _link_visual(child_offset: np.ndarray, radius: float) -> str:
  """A capsule from this link's joint to the next joint, plus a dark joint housing along z."""
  parts = [f'<geom type="capsule" size="{radius * 1.1:.4g}" fromto="0 0 -{radius:.4g} 0 0 {radius:.4g}" '
           f'rgba="{_JOINT_RGBA}" {collision_attrs("visual")} mass="0"/>']
  if np.linalg.norm(child_offset) > 1e-3:
    parts.append(f'<geom type="capsule" size="{radius:.4g}" fromto="0 0 0 {_fmt(child_offset)}" '
                 f'rgba="{_LINK_RGBA}" {collision_attrs("visual")} mass="0"/>')
  return "".join(parts)


def _hand_xml() -> str:
  """Hand body: palm box, two sliding fingers with pads, the TCP site and the wrist camera."""
  grip = collision_attrs("gripper")
  finger = lambda name, sign: (
      f'<body name="{name}_body" pos="0 0 0.0584">'
      f'<inertial pos="0 0 0.03" mass="0.015" diaginertia="2e-5 2e-5 5e-6"/>'
      f'<joint name="{name}" type="slide" axis="0 {sign} 0" range="0 {FINGER_MAX}" damping="10" armature="0.01"/>'
      f'<geom name="{name}_pad" type="box" size="0.011 0.005 0.027" pos="0 {sign * 0.005} 0.027" '
      f'rgba="0.2 0.2 0.22 1" friction="1.5 0.02 0.001" {grip}/>'
      f'</body>')
  # The wrist camera sits on the palm's +x side and looks along the approach axis (+z of the hand),
  # tilted 15 degrees towards the fingers so they and what they grasp stay in view. MuJoCo cameras
  # look along their -z: here -z_cam = (-0.26, 0, 0.966) in the hand frame, image up = +x.
  return (
      f'<body name="{HAND_BODY}" pos="0 0 {FLANGE_D}" quat="{_fmt([np.cos(HAND_YAW / 2), 0, 0, np.sin(HAND_YAW / 2)])}">'
      f'<inertial pos="0 0 0.03" mass="0.73" diaginertia="0.002 0.0005 0.002"/>'
      f'<geom name="palm" type="box" size="0.025 0.095 0.028" pos="0 0 0.03" rgba="0.95 0.95 0.97 1" {grip}/>'
      f'<site name="{TCP_SITE}" pos="0 0 {TCP_OFFSET}" size="0.005" rgba="1 0 0 0" group="4"/>'
      f'<camera name="{WRIST_CAMERA}" pos="0.05 0 0.045" xyaxes="0 1 0 0.966 0 0.26" fovy="70"/>'
      + finger("finger_left", 1) + finger("finger_right", -1) +
      '</body>')


def robot_xml(base_pos=(0.0, 0.0, 0.0)) -> RobotXML:
  """MJCF of the arm mounted at `base_pos` (world frame, joint-1 axis vertical)."""
  bodies = []
  child_offsets = []
  for i in range(7):
    if i + 1 < 7:
      a, d, alpha = DH_PARAMS[i + 1]
      child_offsets.append(_rx(alpha) @ np.array([a, 0.0, d]))
    else:
      child_offsets.append(np.array([0.0, 0.0, FLANGE_D]))
  for i, (a, d, alpha) in enumerate(DH_PARAMS):
    pos = _rx(alpha) @ np.array([a, 0.0, d])
    radius = 0.06 if i < 4 else 0.045
    bodies.append(
        f'<body name="link{i + 1}" pos="{_fmt(pos)}" quat="{_fmt(_rx_quat(alpha))}" gravcomp="1">'
        f'<inertial pos="0 0 0" mass="{_LINK_MASS[i]}" diaginertia="{_fmt([0.01 * _LINK_MASS[i]] * 3)}"/>'
        f'<joint name="{ARM_JOINTS[i]}" axis="0 0 1" range="{JOINT_LOWER[i]} {JOINT_UPPER[i]}" '
        f'damping="1" armature="0.1"/>'
        + _link_visual(child_offsets[i], radius))
  hand = _hand_xml().replace(f'<body name="{HAND_BODY}"', f'<body name="{HAND_BODY}" gravcomp="1"', 1)
  base = (f'<body name="link0" pos="{_fmt(base_pos)}">'
          f'<geom type="capsule" size="0.07" fromto="0 0 0.02 0 0 0.26" rgba="{_LINK_RGBA}" {collision_attrs("visual")}/>'
          f'<geom type="box" size="0.11 0.11 0.02" pos="0 0 0.02" rgba="{_JOINT_RGBA}" {collision_attrs("visual")}/>')
  worldbody = base + "".join(bodies) + hand + "</body>" * 7 + "</body>"
  actuators = "".join(
      f'<position name="act_{j}" joint="{j}" kp="{kp}" kv="{kv}" ctrlrange="{lo} {hi}" '
      f'forcerange="-{tau} {tau}"/>'
      for j, kp, kv, lo, hi, tau in zip(ARM_JOINTS, _KP, _KV, JOINT_LOWER, JOINT_UPPER,
                                        TORQUE_LIMIT * SERVO_TORQUE_SCALE))
  # Both fingers get the same command: a coupled parallel jaw, as the Panda's single gripper motor.
  actuators += "".join(
      f'<position name="act_{f}" joint="{f}" kp="300" kv="20" ctrlrange="0 {FINGER_MAX}" forcerange="-70 70"/>'
      for f in FINGER_JOINTS)
  return RobotXML(worldbody=worldbody, actuators=actuators)
