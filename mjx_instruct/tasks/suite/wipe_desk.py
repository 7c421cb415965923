"""wipe_desk: grasp the sponge and wipe the dirt off the desk (RLBench `wipe_desk`).

A free sponge (12.5 x 5.8 x 3.3 cm box, 90 g, graspable) lies beside a 24 x 24 cm area on the
table that holds 20 dirt specks (5 x 5 x 1 mm, brown, static and non-colliding, re-drawn
uniformly in the area every episode). The layout is placed at a random spot with a random yaw
(+-180 degrees), kept so that every hand pose lies in the workspace. One variation. Success:
every speck has been wiped off.

A speck is wiped off once the sponge's underside has covered it with the sponge on the table
(its centre within 1 cm of its resting height). `evaluate` runs after every macro step, so it
checks the sponge's footprint at 9 points along the straight line from where the sponge was
after the previous macro step to where it is now (the sponge's current yaw), the path of a
straight macro step; each speck is latched as wiped in the task state and hidden (sunk into
the table) for the renderer.
The expert grasps the sponge top-down across its width (it is welded to the hand), lifts it to
5 cm above the area's corner, lowers it onto the table and wipes two 24 cm strokes, there and
back, its long side across the strokes, shifting 12 cm between them.
Differences from RLBench: RLBench has 50 specks in a 30 x 30 cm area and deletes a speck when a
sensing pad under the sponge touches it; ours has 20 specks (each is a body, drawn by the
renderer) in a 24 x 24 cm area, which two strokes of the 12.5 cm sponge cover, and tests the
footprint along each macro step's path; the expert wipes in 2 strokes instead of a 25-point
zig-zag arc and keeps holding the sponge at the end.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register

WORKSPACE_LOW, WORKSPACE_HIGH = (0.0, -0.27), (0.42, 0.27)
SPONGE_HALF = np.array([0.0625, 0.029, 0.0165])   # long along the sponge's x
SPECK_COUNT = 20
SPECK_HALF = np.array([0.0025, 0.0025, 0.0005])
AREA_HALF = 0.12                                  # the dirty square, centred on the task origin
SPONGE_START = np.array([0.0, -(AREA_HALF + SPONGE_HALF[0] + 0.015), SPONGE_HALF[2]])  # long side along the task's y
LANES = np.array([-0.06, 0.06])                   # the strokes' centre lines along the task's y
STROKE_HALF = 0.12                                # the strokes run along the task's x
LIFT = 0.05
ON_TABLE = 0.01                                   # the sponge wipes while its centre is this close to its rest height
PATH_POINTS = 9                                   # footprint tests along a macro step's straight path
HIDDEN_Z = TABLE_Z - 0.02                         # wiped specks sink into the table top


@struct.dataclass
class WipeState:
  origin: jax.Array    # (3,) task origin on the table
  yaw: jax.Array       # () task yaw
  specks: jax.Array    # (SPECK_COUNT, 3) speck centres
  wiped: jax.Array     # (SPECK_COUNT,) bool, latched
  last_sponge: jax.Array  # (3,) sponge centre after the previous macro step


def _task_point(s: WipeState, p):
  return transforms.from_yaw_frame(s.origin, s.yaw, jnp.asarray(p, jnp.float32))


def wipe_path():
  """The sponge centre's stops in the task frame from the corner on: a stroke, a shift, the stroke back."""
  z = SPONGE_HALF[2]
  return np.array([[-STROKE_HALF, LANES[0], z], [STROKE_HALF, LANES[0], z],
                   [STROKE_HALF, LANES[1], z], [-STROKE_HALF, LANES[1], z]])


@register
class WipeDesk(Task):
  name = "wipe_desk"
  variation_count = 1
  max_steps = 8

  def objects(self):
    x, y, z = SPONGE_HALF
    sponge = (f'<body name="sponge" pos="0 0 {TABLE_Z + z}"><freejoint name="sponge"/>'
              f'<geom name="sponge" type="box" size="{x} {y} {z}" mass="0.09" rgba="0.95 0.85 0.2 1" '
              f'{collision_attrs("object")}/>'
              f'<site name="sponge_grasp" size="0.004" rgba="0 0 0 0" group="4"/></body>')
    sx, sy, sz = SPECK_HALF
    specks = "".join(
        f'<body name="speck{k}" pos="0 0 {HIDDEN_Z}"><geom name="speck{k}" type="box" size="{sx} {sy} {sz}" '
        f'rgba="0.58 0.29 0 1" {collision_attrs("visual")}/></body>' for k in range(SPECK_COUNT))
    return SceneObjects(worldbody=sponge + specks, graspables=(Graspable("sponge", "sponge_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._sponge = scene.body_id("sponge")
    self._sponge_qpos = scene.joint_qpos("sponge")
    self._specks = np.array([scene.body_id(f"speck{k}") for k in range(SPECK_COUNT)])

  def instructions(self, variation):
    self.check_variation(variation)
    return ("wipe dirt off the desk",
            "use the sponge to clean up the desk",
            "remove the dirt from the desk",
            "grip the sponge and wipe it back and forth over any dirt you see",
            "clean up the mess",
            "wipe the dirt up")

  def sample(self, rng, variation, init):
    rng_yaw, rng_xy, rng_specks = jax.random.split(rng, 3)
    yaw = jax.random.uniform(rng_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
    quat = transforms.yaw_quat(yaw)
    # The task origin is drawn so that every hand pose lies in the workspace.
    hand_xy = transforms.quat_rotate(quat[None], jnp.asarray(np.vstack([SPONGE_START, wipe_path()])))[:, :2]
    low = jnp.asarray(WORKSPACE_LOW) - jnp.min(hand_xy, axis=0)
    high = jnp.asarray(WORKSPACE_HIGH) - jnp.max(hand_xy, axis=0)
    origin = jnp.append(jax.random.uniform(rng_xy, (2,), minval=low, maxval=high), TABLE_Z)
    speck_xy = jax.random.uniform(rng_specks, (SPECK_COUNT, 2), minval=-(AREA_HALF - SPECK_HALF[0]),
                                  maxval=AREA_HALF - SPECK_HALF[0])
    s = WipeState(origin=origin, yaw=yaw, specks=jnp.zeros((SPECK_COUNT, 3)), wiped=jnp.zeros(SPECK_COUNT, bool),
                  last_sponge=jnp.zeros(3))
    specks = jax.vmap(lambda xy: _task_point(s, jnp.append(xy, SPECK_HALF[2])))(speck_xy)
    sponge = _task_point(s, SPONGE_START)
    sponge_quat = transforms.yaw_quat(yaw + jnp.pi / 2)
    qpos = set_free_pose(init.qpos, self._sponge_qpos, sponge, sponge_quat)
    body_pos = init.body_pos.at[self._specks].set(specks)
    return init.replace(qpos=qpos, body_pos=body_pos, task=s.replace(specks=specks, last_sponge=sponge))

  def evaluate(self, d, episode):
    s = episode.task
    pos, quat = d.xpos[self._sponge], d.xquat[self._sponge]
    path = s.last_sponge + jnp.linspace(0.0, 1.0, PATH_POINTS)[:, None] * (pos - s.last_sponge)
    on_table = path[:, 2] < TABLE_Z + SPONGE_HALF[2] + ON_TABLE
    offsets = s.specks[None, :, :2] - path[:, None, :2]                  # (points, specks, 2)
    local = transforms.quat_rotate(transforms.quat_conj(quat), jnp.pad(offsets, ((0, 0), (0, 0), (0, 1))))
    covered = jnp.all(jnp.abs(local[..., :2]) <= jnp.asarray(SPONGE_HALF[:2], jnp.float32), axis=-1)
    wiped = s.wiped | jnp.any(covered & on_table[:, None], axis=0)
    body_pos = episode.body_pos.at[self._specks, 2].set(jnp.where(wiped, HIDDEN_Z, s.specks[:, 2]))
    episode = episode.replace(body_pos=body_pos, task=s.replace(wiped=wiped, last_sponge=pos))
    return jnp.all(wiped), episode

  def expert(self, episode):
    return pad_plan(wipe_actions(episode.task), self.max_steps)


def wipe_actions(s: WipeState, grasp: float = 0.0, strokes: int = 3):
  """The expert's macro steps; `grasp` is the gripper command from the grasp on, `strokes` the moves on the table."""
  # The fingers close across the sponge's width (the task's x); the gripper is symmetric, so the
  # hand's yaw is folded into [-pi/2, pi/2].
  yaw = jnp.mod(s.yaw + jnp.pi, jnp.pi) - jnp.pi / 2
  up = np.array([0.0, 0.0, LIFT])
  path = wipe_path()
  stops = [action(_task_point(s, p), grasp, yaw) for p in path[1:1 + strokes]]
  return [action(_task_point(s, SPONGE_START + up), 1.0, yaw), action(_task_point(s, SPONGE_START), grasp, yaw),
          action(_task_point(s, path[0] + up), grasp, yaw), action(_task_point(s, path[0]), grasp, yaw)] + stops
