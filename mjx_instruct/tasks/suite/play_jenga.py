"""play_jenga: pull the protruding brick out of the jenga tower (RLBench `play_jenga`).

A tower of 14 bricks (20 x 6.7 x 3.3 cm) in five alternating layers of three, the top layer's
middle brick missing, stands at a random spot with a yaw in +-22.5 degrees. Thirteen bricks are
static, as in RLBench, so the tower cannot topple; the target, the middle brick of the third
layer, is free (0.44 kg) and sticks 8 cm out of the tower's face towards the robot. One
variation. Success: no part of the target (27 points: its corners, edge and face centres and its
centre) lies in the tower's 20 x 20 x 17 cm region, and nothing is grasped. The 13 static bricks
cannot move, so RLBench's test that they are still in the tower region always holds and is left
out.

The expert comes down on the protruding end from 8 cm above, grips it across its width, pulls
it 18 cm straight out along its length and lets go (the brick drops onto the table).
Differences from RLBench: the expert grasps the protruding end from above instead of reaching
it horizontally from 8 cm in front of it; the target collides only with the finger pads and
palm, the table and the three bricks of the layer it rests on (the static bricks touch nothing
else, so the hand passes through them where it would brush them), which keeps the contact pairs
few.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, TASK_PAIR, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

BRICK_HALF = (0.10, 0.0335, 0.0165)   # long along its local x
BRICK_PITCH = 0.068                    # between neighbours in a layer: 1 mm gaps
LAYERS = 5
TARGET_LAYER = 2                       # the target is this layer's middle brick
PROTRUSION = 0.08                      # out of the tower's -x face (towards the robot)
GRASP_FROM_END = 0.04                  # grasp point from the protruding end, along the brick
PRE_GRASP = 0.08                       # the hand comes down from this high above the grasp point
PULL = 0.18
TARGET_MASS = 0.44
TOWER_REGION_HALF = (0.10, 0.10, 0.085)  # the tower's footprint by 17 cm, above the table
MAX_YAW = np.pi / 8
# Tower centre (world, on the table), kept so that the hand's poses lie in the arm's workspace.
SPAWN_LOW, SPAWN_HIGH = (0.34, -0.15), (0.42, 0.15)
TARGET_CENTER = np.array([-PROTRUSION, 0.0, (TARGET_LAYER + 0.5) * 2 * BRICK_HALF[2]])  # tower frame
GRASP_POINT = TARGET_CENTER + np.array([-BRICK_HALF[0] + GRASP_FROM_END, 0.0, 0.0])      # tower frame
_WOOD = ("0.95 0.86 0.68 1", "0.88 0.76 0.56 1")  # alternating layer shades, so the layers read in images


def _static_bricks():
  """(layer, slot, centre) of the 13 static bricks in the tower frame; even layers run along x, odd along y."""
  bricks = []
  for layer in range(LAYERS):
    for slot in (-1, 0, 1):
      if slot == 0 and layer in (TARGET_LAYER, LAYERS - 1):
        continue
      across = slot * BRICK_PITCH
      x, y = (0.0, across) if layer % 2 == 0 else (across, 0.0)
      bricks.append((layer, slot, (x, y, (layer + 0.5) * 2 * BRICK_HALF[2])))
  return bricks


def _region_points() -> np.ndarray:
  """(27, 3) points of a brick in its own frame: a 3 x 3 x 3 grid over its box."""
  grid = np.stack(np.meshgrid(*[(-1.0, 0.0, 1.0)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
  return grid * np.asarray(BRICK_HALF)


@struct.dataclass
class JengaState:
  tower: jax.Array   # (3,) tower centre on the table
  yaw: jax.Array     # () tower yaw


@register
class PlayJenga(Task):
  name = "play_jenga"
  variation_count = 1
  max_steps = 3

  def objects(self):
    hx, hy, hz = BRICK_HALF
    # The layer under the target carries the task's pair bit, which only the target accepts;
    # the other static bricks collide with nothing.
    under_target = f'contype="{TASK_PAIR}" conaffinity="0"'
    static = "".join(
        f'<geom name="brick{layer}_{slot + 1}" type="box" size="{(hx, hy)[layer % 2]} {(hy, hx)[layer % 2]} {hz}" '
        f'pos="{x:.4f} {y:.4f} {z:.4f}" rgba="{_WOOD[layer % 2]}" '
        f'{under_target if layer == TARGET_LAYER - 1 else collision_attrs("visual")}/>'
        for layer, slot, (x, y, z) in _static_bricks())
    tower = f'<body name="jenga_tower" pos="0 0 {TABLE_Z}">{static}</body>'
    target_attrs = f'contype="0" conaffinity="{CONTYPE["world"] | CONTYPE["gripper"] | TASK_PAIR}"'
    grasp = GRASP_POINT - TARGET_CENTER
    target = (f'<body name="target_brick" pos="0 0 {TABLE_Z + TARGET_CENTER[2]}"><freejoint name="target_brick"/>'
              f'<geom name="target_brick" type="box" size="{hx} {hy} {hz}" mass="{TARGET_MASS}" '
              f'rgba="{_WOOD[TARGET_LAYER % 2]}" {target_attrs}/>'
              f'<site name="target_brick_grasp" pos="{grasp[0]:.4f} 0 0" size="0.004" rgba="0 0 0 0" group="4"/>'
              '</body>')
    return SceneObjects(worldbody=tower + target, graspables=(Graspable("target_brick", "target_brick_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._tower = scene.body_id("jenga_tower")
    self._target = scene.body_id("target_brick")
    self._target_qpos = scene.joint_qpos("target_brick")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("play jengaTake the protruding block out of the jenga tower without the tower toppling",
            "Keeping the tower from tumbling, remove the protruding jenga block",
            "Ensuring the jenga tower remains in place, slide the protruding block out")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw = jax.random.split(rng)
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
    quat = transforms.yaw_quat(yaw)
    tower = jnp.append(jax.random.uniform(rng_xy, (2,), minval=jnp.asarray(SPAWN_LOW), maxval=jnp.asarray(SPAWN_HIGH)),
                       TABLE_Z)
    episode = place_body(init, self._tower, tower, quat)
    target = tower + transforms.quat_rotate(quat, jnp.asarray(TARGET_CENTER, jnp.float32))
    return episode.replace(qpos=set_free_pose(episode.qpos, self._target_qpos, target, quat),
                           task=JengaState(tower=tower, yaw=yaw))

  def evaluate(self, d, episode):
    s = episode.task
    points = d.xpos[self._target] + transforms.quat_rotate(d.xquat[self._target][None],
                                                           jnp.asarray(_region_points(), jnp.float32))
    region_center = jnp.array([0.0, 0.0, TOWER_REGION_HALF[2]])
    local = transforms.to_yaw_frame(s.tower, s.yaw, points) - region_center
    in_tower = jnp.any(jnp.all(jnp.abs(local) <= jnp.asarray(TOWER_REGION_HALF, jnp.float32), axis=-1))
    return ~in_tower & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    return pad_plan(pull_actions(episode.task), self.max_steps)


def pull_actions(s: JengaState, grasp: float = 0.0, pull: float = PULL, release: float = 1.0):
  """The expert's macro steps: `grasp` is the gripper command at the grasp, `pull` how far the brick is pulled,
  `release` the command at the end of the pull."""
  world = lambda p: transforms.from_yaw_frame(s.tower, s.yaw, jnp.asarray(p, jnp.float32))
  grasp_point = world(GRASP_POINT)
  # The fingers close across the brick's width, along the tower's y axis.
  return [action(grasp_point + jnp.array([0.0, 0.0, PRE_GRASP]), 1.0, s.yaw), action(grasp_point, grasp, s.yaw),
          action(world(GRASP_POINT - np.array([pull, 0.0, 0.0])), release, s.yaw)]
