"""slide_block_to_target: push the cube onto the green target patch (RLBench `slide_block_to_target`).

A free 5.6 cm cube (0.36 kg) and a static green 10 x 10 cm patch 17.5 cm to the cube's left in
the task frame; the task frame is placed at a random spot with a random yaw (+-180 degrees), so
the push can point any way. One variation. Success: the cube's footprint covers the 1 cm square
at the patch centre and the cube rests on the table.

The cube is not graspable (RLBench registers no graspable either): closing on it attaches
nothing, so only pushing moves it. The expert drops to 10 cm behind the cube at its mid-height
with the fingers half closed, then pushes along the line to the target in one straight macro
step, the two finger pads flat against the cube's face.
Differences from RLBench: the layout is kept inside the trimmed workspace (the README's x 0-0.4 m,
|y| < 0.3 m) along the whole push, and the expert has an extra first step above the pre-push pose
so the descent cannot clip the cube.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, SceneObjects
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

WORKSPACE_LOW, WORKSPACE_HIGH = (0.0, -0.27), (0.4, 0.27)
BLOCK_HALF = 0.028
TARGET_OFFSET = 0.175     # patch centre from the cube centre along the task's +y
PRE_PUSH = 0.10           # TCP starts this far behind the cube centre
PAD_HALF_DEPTH = 0.011    # finger pad half thickness along the push (hand x)
COVER_HALF = 0.005        # the 1 cm square that the cube must cover


@struct.dataclass
class SlideState:
  block: jax.Array    # (3,) cube centre at reset
  target: jax.Array   # (3,) patch centre on the table
  push_dir: jax.Array  # (3,) unit vector from the cube to the patch


@register
class SlideBlockToTarget(Task):
  name = "slide_block_to_target"
  variation_count = 1
  max_steps = 4

  def objects(self):
    block = (f'<body name="block" pos="0 0 {TABLE_Z + BLOCK_HALF}"><freejoint name="block"/>'
             f'<geom name="block" type="box" size="{BLOCK_HALF} {BLOCK_HALF} {BLOCK_HALF}" mass="0.36" '
             f'rgba="0.85 0.1 0.1 1" friction="0.6 0.01 0.001" {collision_attrs("object")}/></body>')
    return SceneObjects(worldbody=block + fixtures.marker_xml("target", "box", "0.05 0.05 0.0005", "0 0.8 0 1"))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = scene.joint_qpos("block")
    self._block = scene.body_id("block")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("slide the block to target", "slide the block onto the target",
            "push the block until it is sitting on top of the target", "slide the block towards the green target",
            "cover the target with the block by pushing the block in its direction")

  def sample(self, rng, variation, init):
    rng_yaw, rng_xy = jax.random.split(rng)
    yaw = jax.random.uniform(rng_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
    push = transforms.quat_rotate(transforms.yaw_quat(yaw), jnp.array([0.0, 1.0, 0.0]))
    # The cube's spot is drawn so that the pre-push pose and the patch both lie in the workspace.
    ends = jnp.stack([-PRE_PUSH * push[:2], TARGET_OFFSET * push[:2]])
    low = jnp.asarray(WORKSPACE_LOW) - jnp.min(ends, axis=0)
    high = jnp.asarray(WORKSPACE_HIGH) - jnp.max(ends, axis=0)
    xy = jax.random.uniform(rng_xy, (2,), minval=low, maxval=high)
    block = jnp.append(xy, TABLE_Z + BLOCK_HALF)
    target = jnp.append(xy + TARGET_OFFSET * push[:2], TABLE_Z)
    qpos = set_free_pose(init.qpos, self._qpos, block, transforms.yaw_quat(yaw))
    episode = place_body(init.replace(qpos=qpos), self.scene.body_id("target"), target + jnp.array([0, 0, 0.0005]))
    return episode.replace(task=SlideState(block=block, target=target, push_dir=push))

  def evaluate(self, d, episode):
    pos, quat = d.xpos[self._block], d.xquat[self._block]
    local = transforms.quat_rotate(transforms.quat_conj(quat), episode.task.target - pos)
    covers = jnp.all(jnp.abs(local[:2]) <= BLOCK_HALF - COVER_HALF)
    resting = pos[2] < TABLE_Z + BLOCK_HALF + 0.01
    return covers & resting, episode

  def expert(self, episode):
    s = episode.task
    # The pads are symmetric, so the hand's x axis may point along the push either way: fold the
    # yaw into [-pi/2, pi/2], the comfortable half of the wrist's range.
    yaw = jnp.arctan2(s.push_dir[1], s.push_dir[0])
    yaw = jnp.mod(yaw + jnp.pi / 2, jnp.pi) - jnp.pi / 2
    start = s.block - PRE_PUSH * s.push_dir
    end = s.target + jnp.array([0.0, 0.0, BLOCK_HALF]) - (BLOCK_HALF + PAD_HALF_DEPTH) * s.push_dir
    return pad_plan([action(start + jnp.array([0.0, 0.0, 0.08]), 0.5, yaw), action(start, 0.5, yaw),
                     action(end, 0.5, yaw)], self.max_steps)
