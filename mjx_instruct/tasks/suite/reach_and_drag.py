"""reach_and_drag: with a stick, drag the cube onto the target of the named colour (RLBench `reach_and_drag`).

A free 8 cm cube (0.5 kg); a stick (1.3 x 1.3 x 36 cm, 60 g, graspable) leaning across the cube
at about 19 degrees, its low end on the table, its middle on the cube's top edge and its raised
end just past the cube; a static 13 x 13 cm target patch 24 cm from the cube, square to the
stick's run. The layout is placed at a random spot with a random yaw (+-180 degrees), kept so
that every hand pose and the target lie in the workspace and the stick's low end on the table.
Variations: the 20 RLBench target colours. Success: the cube's centre is in the 10 x 10 cm
square over the target's centre (the target's frame) and the cube rests on the table (1 cm).

The expert grasps the stick top-down near its raised end (it is welded to the hand as it
leans), lifts it, turns the hand 19 degrees about the closing axis so the stick lies level,
carries it over to the cube's far side, lowers it to 3 cm above the table 1.5 cm behind the far
face, the hand 10 cm to the cube's side, and drags it towards the target in three straight
steps (so the cube never outruns the stick) until the cube's centre is on the target's centre.
Its hand yaw is the task's plus 90 degrees wherever the arm reaches that (task yaws up to 1.7 rad)
and minus 90 beyond: the two grip alike, but with minus 90 the drag lost the cube in 6% of all
episodes (benchmarks/RESULTS.md).
Differences from RLBench: RLBench's expert tilts the stick 32 degrees over the cube to drop its
tip behind it; ours lays the levelled stick across the far face, a rake's pull, because the
tip's single contact point turns the cube away. The stick collides as a row of 18 beads (its
drawn box does not collide): MJX's box-box and capsule-box contacts between the thin stick and
the cube's face collapse to one point at the face's edge, which turns the cube and sends it
sideways. The stick turns as if 20 times heavier (its mass and weight are its own), because the
hand-stick weld's stiffness scales with the welded body's inertia: with the stick's own it
yields 2.6 degrees under the stick's weight and up to 24 under the drag.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import colors, fixtures
from mjx_instruct.tasks.base import TOP_DOWN, Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

WORKSPACE_LOW, WORKSPACE_HIGH = (0.0, -0.27), (0.4, 0.27)
# The stick's low end only has to stay on the table, clear of the robot's base.
STICK_END_LOW, STICK_END_HIGH = (-0.15, -0.45), (0.6, 0.45)
CUBE_HALF = 0.04
STICK_HALF_LENGTH, STICK_HALF_WIDTH = 0.18, 0.0065   # drawn as a box, long along its local x
# It collides as beads (spheres as thick as the stick, 2 cm apart along its axis); the expert
# pushes the cube's face with its middle bead and the two either side of it.
BEADS = np.arange(-0.17, 0.1701, 0.02)
EDGE_BEAD = 12             # the bead (7 cm past the centre) that rests on the cube's edge
STICK_MASS = 0.06
# Inertia (about the stick's axis, across it) of a stick 20 times heavier: the weld then holds it
# within 0.1 degree.
STICK_INERTIA = (1e-4, 20 * STICK_MASS * (2 * STICK_HALF_LENGTH) ** 2 / 12)
TARGET_OFFSET = 0.24       # target centre from the cube centre along the task's -x
TARGET_HALF = 0.065
SUCCESS_HALF = 0.05
GRASP_ALONG = 0.15         # grasp point (a bead) from the stick's centre towards its raised end
LIFT = 0.10
BEHIND_GAP = 0.015         # between the stick's side and the cube's far face before the drag
HAND_BESIDE = 0.10         # the hand to the cube's side along the levelled stick: bead 11 on the face's centre
PUSH_HEIGHT = 0.03         # the levelled stick's axis above the table: low, so the cube slides upright
DRAG_STEPS = 3             # the drag is split so the cube never outruns the stick
PLUS_HAND_YAW_MAX = 1.7    # task yaw (rad) above which the hand at task yaw + 90 degrees is out of reach


def _stick_rest():
  """The leaning stick's tilt, centre (task frame) and unit vector along it towards the raised end.

  Its lowest bead rests on the table and bead EDGE_BEAD on the cube's top edge on the task's -y
  side; the stick lies in the plane x = 0, rising towards +y.
  """
  low, on_edge, r = BEADS[0], BEADS[EDGE_BEAD], STICK_HALF_WIDTH
  # (on_edge - low) sin(tilt) - r cos(tilt) = 2 CUBE_HALF - r, solved by fixed-point iteration.
  tilt = 0.35
  for _ in range(20):
    tilt = np.arcsin((2 * CUBE_HALF - r + r * np.cos(tilt)) / (on_edge - low))
  c, s = np.cos(tilt), np.sin(tilt)
  y = -CUBE_HALF - r * s - on_edge * c
  return tilt, np.array([0.0, y, r - low * s]), np.array([0.0, c, s])


STICK_TILT, STICK_CENTER, STICK_AXIS = _stick_rest()
GRASP_POINT = STICK_CENTER + GRASP_ALONG * STICK_AXIS   # task frame, the TCP at the grasp
# Levelled (the hand turned by -STICK_TILT about the task's x axis), the stick runs along the
# task's y axis through the TCP. Before the drag the TCP holds it across the cube's far face,
# BEHIND_GAP behind it, with the cube's centre HAND_BESIDE along the stick from the hand.
BEHIND = np.array([CUBE_HALF + STICK_HALF_WIDTH + BEHIND_GAP, HAND_BESIDE, PUSH_HEIGHT])
DRAG_END = BEHIND - np.array([TARGET_OFFSET + BEHIND_GAP, 0.0, 0.0])
HAND_POINTS = np.stack([GRASP_POINT, BEHIND, DRAG_END])


def _stick_quat() -> np.ndarray:
  """The stick's orientation in the task frame: local x along STICK_AXIS (yaw +90 degrees, then pitch up).

  The product (cy, 0, 0, sy) * (cp, 0, sp, 0) written out in numpy: jnp here would start JAX's backend
  at import, which multi-host runs forbid before jax.distributed.initialize."""
  cy, sy = np.float32(np.cos(np.pi / 4)), np.float32(np.sin(np.pi / 4))
  cp, sp = np.float32(np.cos(-STICK_TILT / 2)), np.float32(np.sin(-STICK_TILT / 2))
  return np.array([cy * cp, -(sy * sp), cy * sp, sy * cp], np.float32)


STICK_QUAT = _stick_quat()


@struct.dataclass
class DragState:
  cube: jax.Array      # (3,) cube centre at reset
  yaw: jax.Array       # () task yaw
  target: jax.Array    # (3,) target centre on the table


@register
class ReachAndDrag(Task):
  name = "reach_and_drag"
  variation_count = len(colors.COLOR_NAMES)
  max_steps = 8

  def objects(self):
    cube = (f'<body name="cube" pos="0 0 {TABLE_Z + CUBE_HALF}"><freejoint name="cube"/>'
            f'<geom name="cube" type="box" size="{CUBE_HALF} {CUBE_HALF} {CUBE_HALF}" mass="0.5" '
            f'rgba="0.85 0.85 0.8 1" {collision_attrs("object")}/></body>')
    # The beads grip the cube's face (friction 1.5), so it does not slide along the stick.
    beads = "".join(
        f'<geom type="sphere" size="{STICK_HALF_WIDTH}" pos="{b:.4f} 0 0" group="3" '
        f'rgba="0.45 0.3 0.15 1" friction="1.5 0.01 0.001" {collision_attrs("object")}/>' for b in BEADS)
    stick = (f'<body name="stick" pos="0 0 {TABLE_Z + 0.2}"><freejoint name="stick"/>'
             f'<inertial pos="0 0 0" mass="{STICK_MASS}" '
             f'diaginertia="{STICK_INERTIA[0]} {STICK_INERTIA[1]:.6f} {STICK_INERTIA[1]:.6f}"/>'
             f'<geom name="stick" type="box" size="{STICK_HALF_LENGTH} {STICK_HALF_WIDTH} {STICK_HALF_WIDTH}" '
             f'mass="0" rgba="0.45 0.3 0.15 1" {collision_attrs("visual")}/>{beads}'
             f'<site name="stick_grasp" pos="{GRASP_ALONG} 0 0" size="0.004" rgba="0 0 0 0" group="4"/></body>')
    target = fixtures.marker_xml("target", "box", f"{TARGET_HALF} {TARGET_HALF} 0.0005")
    return SceneObjects(worldbody=cube + stick + target, graspables=(Graspable("stick", "stick_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._cube = scene.body_id("cube")
    self._cube_qpos = scene.joint_qpos("cube")
    self._stick_qpos = scene.joint_qpos("stick")
    self._target_geom = scene.geom_id("target")

  def instructions(self, variation):
    c = colors.COLOR_NAMES[self.check_variation(variation)]
    return (f"use the stick to drag the cube onto the {c} target",
            f"pick up the stick and use it to push or pull the cube onto the {c} target",
            f"drag the block towards the {c} square on the table top",
            "grasping the stick by one end, pick it up and use the its other end to move the block onto the "
            f"{c} target")

  def sample(self, rng, variation, init):
    rng_yaw, rng_xy = jax.random.split(rng)
    yaw = jax.random.uniform(rng_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
    quat = transforms.yaw_quat(yaw)
    target_offset = jnp.array([-TARGET_OFFSET, 0.0, 0.0])
    # The cube's spot is drawn so that the hand's poses and the target lie in the workspace, and
    # the stick's low end on the table.
    stick_end = STICK_CENTER - STICK_HALF_LENGTH * STICK_AXIS
    inner = transforms.quat_rotate(quat[None], jnp.concatenate([jnp.asarray(HAND_POINTS), target_offset[None]]))[:, :2]
    outer = transforms.quat_rotate(quat, jnp.asarray(stick_end))[:2]
    low = jnp.maximum(jnp.asarray(WORKSPACE_LOW) - jnp.min(inner, axis=0), jnp.asarray(STICK_END_LOW) - outer)
    high = jnp.minimum(jnp.asarray(WORKSPACE_HIGH) - jnp.max(inner, axis=0), jnp.asarray(STICK_END_HIGH) - outer)
    xy = jax.random.uniform(rng_xy, (2,), minval=low, maxval=high)
    cube = jnp.append(xy, TABLE_Z + CUBE_HALF)
    on_table = jnp.append(xy, TABLE_Z)
    target = on_table + transforms.quat_rotate(quat, target_offset)
    stick = on_table + transforms.quat_rotate(quat, jnp.asarray(STICK_CENTER))
    qpos = set_free_pose(init.qpos, self._cube_qpos, cube, quat)
    qpos = set_free_pose(qpos, self._stick_qpos, stick, transforms.quat_mul(quat, jnp.asarray(STICK_QUAT)))
    episode = place_body(init.replace(qpos=qpos), self.scene.body_id("target"), target + jnp.array([0, 0, 0.0005]),
                         quat)
    rgba = episode.geom_rgba.at[self._target_geom, :3].set(jnp.asarray(colors.COLOR_RGB)[variation])
    return episode.replace(geom_rgba=rgba, task=DragState(cube=cube, yaw=yaw, target=target))

  def evaluate(self, d, episode):
    s = episode.task
    pos = d.xpos[self._cube]
    local = transforms.to_yaw_frame(s.target, s.yaw, pos)
    on_target = jnp.all(jnp.abs(local[:2]) <= SUCCESS_HALF)
    resting = pos[2] < TABLE_Z + CUBE_HALF + 0.01
    return on_target & resting, episode

  def expert(self, episode):
    return pad_plan(drag_actions(episode.task), self.max_steps)


def drag_actions(s: DragState, grasp: float = 0.0):
  """The expert's macro steps; `grasp` is the gripper command from the grasp on."""
  quat = transforms.yaw_quat(s.yaw)
  on_table = s.cube - jnp.array([0.0, 0.0, CUBE_HALF])
  world = lambda p: on_table + transforms.quat_rotate(quat, jnp.asarray(p, jnp.float32))
  # The fingers close across the stick, along the task's x axis: the hand's yaw is the task's plus
  # or minus 90 degrees. The two grip the stick alike, but with minus 90 the drag lost the cube in a
  # third of the task yaws (6% of episodes; the arm, in its other configuration, let the stick slip
  # off the cube's face), so plus 90 is used wherever the arm reaches it, up to PLUS_HAND_YAW_MAX.
  hand_yaw = s.yaw + jnp.where(s.yaw <= PLUS_HAND_YAW_MAX, jnp.pi / 2, -jnp.pi / 2)
  top_down = transforms.quat_mul(transforms.yaw_quat(hand_yaw), jnp.asarray(TOP_DOWN))
  task_x = transforms.quat_rotate(quat, jnp.array([1.0, 0.0, 0.0]))
  level = transforms.quat_mul(transforms.quat_from_axis_angle(task_x, -STICK_TILT), top_down)
  up = np.array([0.0, 0.0, LIFT])
  pose = lambda p, opening, q: action(world(p), opening, quat=q)
  drag = [pose(BEHIND + (DRAG_END - BEHIND) * (k + 1) / DRAG_STEPS, grasp, level) for k in range(DRAG_STEPS)]
  return [pose(GRASP_POINT + up, 1.0, top_down), pose(GRASP_POINT, grasp, top_down),
          pose(GRASP_POINT + up, grasp, top_down), pose(BEHIND + up, grasp, level), pose(BEHIND, grasp, level)] + drag
