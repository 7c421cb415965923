"""The base scene (floor, table, lights, cameras, robot) plus a task's objects, compiled for MJX.

World frame: the table top is at z = TABLE_Z; the arm's joint-1 axis stands at ROBOT_BASE,
0.5 m behind the workspace centre WORKSPACE_CENTER; +x points away from the robot, +y to its
left, +z up (RLBench's layout).

A task contributes a `SceneObjects`: MJCF bodies for the worldbody, optional assets and
actuators, and the graspable parts. For every graspable part the scene adds an inactive weld
between the hand and that body; the controller switches it on when the gripper closes on
the part and off when it opens, the MJX analogue of RLBench attaching grasped objects.
"""

import dataclasses

import jax
import mujoco
import numpy as np
from mujoco import mjx

from mjx_instruct.sim import robot
from mjx_instruct.sim.collision_groups import collision_attrs

TABLE_Z = 0.752
ROBOT_BASE = np.array([-0.3, 0.0, TABLE_Z])
WORKSPACE_CENTER = np.array([0.2, 0.0, TABLE_Z])
CAMERAS = ("wrist", "left_shoulder", "right_shoulder", "front")
DEFAULT_CAMERAS = ("wrist", "left_shoulder", "right_shoulder")

_FIXED_CAMERAS = {  # name: (eye, look-at point), world frame
    "left_shoulder": ((-0.05, 0.55, 1.55), (0.3, -0.05, TABLE_Z)),
    "right_shoulder": ((-0.05, -0.55, 1.55), (0.3, 0.05, TABLE_Z)),
    "front": ((1.25, 0.0, 1.45), (0.15, 0.0, TABLE_Z + 0.1)),
}


@dataclasses.dataclass(frozen=True)
class Graspable:
  """A part the gripper can attach: `body` is welded to the hand when `site` is between the closing fingers."""
  body: str
  site: str


@dataclasses.dataclass(frozen=True)
class SceneObjects:
  """What a task adds to the base scene."""
  worldbody: str
  graspables: tuple[Graspable, ...] = ()
  assets: str = ""
  actuators: str = ""
  # MJX-JAX evaluates every candidate geom pair each substep; with many free objects, keep only
  # the nearest pairs of each collision type (broad-phase cull by bounding spheres).
  max_geom_pairs: int | None = None


@dataclasses.dataclass(frozen=True)
class SceneIds:
  """Static indices into the compiled model, resolved once by name."""
  arm_qpos: np.ndarray        # (7,) qpos addresses of the arm joints
  arm_dof: np.ndarray         # (7,) dof addresses
  finger_qpos: np.ndarray     # (2,)
  arm_ctrl: np.ndarray        # (7,) actuator ids
  finger_ctrl: np.ndarray     # (2,)
  hand_body: int
  tcp_site: int
  grasp_bodies: np.ndarray    # (G,) body ids of graspable parts
  grasp_sites: np.ndarray     # (G,) site ids checked for "between the fingers"
  grasp_welds: np.ndarray     # (G,) equality ids of the hand-part welds


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
  """A compiled scene: the C model (for rendering metadata and CPU checks) and its MJX twin."""
  mj_model: mujoco.MjModel
  mjx_model: mjx.Model
  ids: SceneIds
  xml: str
  home_qpos: np.ndarray  # (nq,) arm at RLBench's start pose, gripper open, objects at their MJCF poses

  def body_id(self, name: str) -> int:
    return _lookup(self.mj_model, mujoco.mjtObj.mjOBJ_BODY, name)

  def geom_id(self, name: str) -> int:
    return _lookup(self.mj_model, mujoco.mjtObj.mjOBJ_GEOM, name)

  def site_id(self, name: str) -> int:
    return _lookup(self.mj_model, mujoco.mjtObj.mjOBJ_SITE, name)

  def joint_qpos(self, name: str) -> int:
    return int(self.mj_model.jnt_qposadr[_lookup(self.mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)])

  def joint_dof(self, name: str) -> int:
    return int(self.mj_model.jnt_dofadr[_lookup(self.mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)])


def _lookup(m: mujoco.MjModel, kind, name: str) -> int:
  idx = mujoco.mj_name2id(m, kind, name)
  if idx < 0:
    raise KeyError(f"no {kind.name[6:].lower()} named {name!r} in the scene")
  return int(idx)


def look_at_xyaxes(eye, target) -> str:
  """MJCF `xyaxes` for a camera at `eye` looking at `target` with world z up (cameras look along -z)."""
  eye, target = np.asarray(eye, float), np.asarray(target, float)
  forward = target - eye
  forward /= np.linalg.norm(forward)
  right = np.cross(forward, [0.0, 0.0, 1.0])
  right /= np.linalg.norm(right)
  up = np.cross(right, forward)
  return " ".join(f"{v:.6f}" for v in (*right, *up))


def _base_worldbody() -> str:
  world = collision_attrs("world")
  table_center = (0.175, 0.0, TABLE_Z - 0.03)
  legs = "".join(
      f'<geom type="box" size="0.03 0.03 {(TABLE_Z - 0.06) / 2:.4f}" pos="{x} {y} {(TABLE_Z - 0.06) / 2:.4f}" '
      f'rgba="0.45 0.32 0.2 1" {collision_attrs("visual")}/>'
      for x in (-0.4, 0.75) for y in (-0.65, 0.65))
  cams = "".join(
      f'<camera name="{name}" pos="{" ".join(map(str, eye))}" xyaxes="{look_at_xyaxes(eye, tgt)}" fovy="55"/>'
      for name, (eye, tgt) in _FIXED_CAMERAS.items())
  return (
      '<light name="sun" directional="true" pos="0 0 3" dir="-0.3 0.2 -1" diffuse="0.8 0.8 0.8"/>'
      f'<geom name="floor" type="plane" size="3 3 0.1" material="floor" {collision_attrs("visual")}/>'
      f'<geom name="table" type="box" size="0.6 0.7 0.03" pos="{" ".join(map(str, table_center))}" '
      f'material="table" {world}/>'
      + legs + cams)


def scene_xml(objects: SceneObjects) -> str:
  """The full MJCF document for the base scene plus `objects`."""
  arm = robot.robot_xml(ROBOT_BASE)
  welds = "".join(
      f'<weld name="grasp_{g.body}" body1="{robot.HAND_BODY}" body2="{g.body}" active="false" '
      f'solref="0.005 1" solimp="0.95 0.99 0.001"/>'
      for g in objects.graspables)
  custom = ("" if objects.max_geom_pairs is None else
            f'<custom><numeric name="max_geom_pairs" data="{objects.max_geom_pairs}"/></custom>')
  return f"""<mujoco model="mjx_instruct">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" iterations="6" ls_iterations="8" cone="pyramidal">
    <flag eulerdamp="disable"/>
  </option>
  <visual><global offwidth="256" offheight="256"/></visual>
  <asset>
    <material name="floor" rgba="0.55 0.55 0.58 1"/>
    <material name="table" rgba="0.76 0.6 0.42 1"/>
    {objects.assets}
  </asset>
  <worldbody>{_base_worldbody()}{arm.worldbody}{objects.worldbody}</worldbody>
  <actuator>{arm.actuators}{objects.actuators}</actuator>
  <equality>{welds}</equality>
  {custom}
</mujoco>"""


def build_scene(objects: SceneObjects = SceneObjects(worldbody="")) -> Scene:
  """Compiles the base scene with `objects` into a C model and an MJX model."""
  xml = scene_xml(objects)
  mj_model = mujoco.MjModel.from_xml_string(xml)
  name = lambda kind, n: _lookup(mj_model, kind, n)
  j = mujoco.mjtObj.mjOBJ_JOINT
  a = mujoco.mjtObj.mjOBJ_ACTUATOR
  ids = SceneIds(
      arm_qpos=np.array([mj_model.jnt_qposadr[name(j, n)] for n in robot.ARM_JOINTS]),
      arm_dof=np.array([mj_model.jnt_dofadr[name(j, n)] for n in robot.ARM_JOINTS]),
      finger_qpos=np.array([mj_model.jnt_qposadr[name(j, n)] for n in robot.FINGER_JOINTS]),
      arm_ctrl=np.array([name(a, f"act_{n}") for n in robot.ARM_JOINTS]),
      finger_ctrl=np.array([name(a, f"act_{n}") for n in robot.FINGER_JOINTS]),
      hand_body=name(mujoco.mjtObj.mjOBJ_BODY, robot.HAND_BODY),
      tcp_site=name(mujoco.mjtObj.mjOBJ_SITE, robot.TCP_SITE),
      grasp_bodies=np.array([name(mujoco.mjtObj.mjOBJ_BODY, g.body) for g in objects.graspables], dtype=np.int32),
      grasp_sites=np.array([name(mujoco.mjtObj.mjOBJ_SITE, g.site) for g in objects.graspables], dtype=np.int32),
      grasp_welds=np.array([name(mujoco.mjtObj.mjOBJ_EQUALITY, f"grasp_{g.body}") for g in objects.graspables],
                           dtype=np.int32),
  )
  if not np.array_equal(ids.arm_qpos, np.arange(7)):
    raise AssertionError("the arm must own qpos[0:7]; task bodies must come after the robot")
  # qpos0 stays the MJCF reference pose (hinge angles are measured from it); the robot's start
  # configuration is a separate vector.
  home_qpos = mj_model.qpos0.copy()
  home_qpos[ids.arm_qpos] = robot.HOME_QPOS
  home_qpos[ids.finger_qpos] = robot.FINGER_MAX
  # On this process's own device: MJX's default, jax.devices()[0], belongs to process 0 of a multi-host run.
  mjx_model = mjx.put_model(mj_model, device=jax.local_devices()[0])
  return Scene(mj_model=mj_model, mjx_model=mjx_model, ids=ids, xml=xml, home_qpos=home_qpos)
