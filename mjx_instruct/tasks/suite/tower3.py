"""tower3: stack the named blocks, in the named order, on the target square (the `tower3` task of the
RLBench forks used with Hiveformer).

Three free 5 cm cubes and a 7.5 cm target square, resampled at least 10 cm apart. Variations: 200
colour sequences of one to three distinct colours from RLBench's 20 (lengths cycle 1, 2, 3; the
colours follow a fixed mixed-radix rule, `SEQUENCES`); the listed blocks take the sequence's colours
and the spare blocks other random ones. Success: every listed block is in the column (+-2.5 cm) above
the square at its place in the order (the k-th 5 cm above the (k-1)-th, +-2 cm), and nothing is
grasped. The expert repeats, per listed block: above it, grasp, lift, above the stack's next level,
down and release, back up.
Differences from the fork: one spawn region around the square instead of four planes; the 200
sequences are a fixed rule here, not a random draw.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import colors, fixtures, placement
from mjx_instruct.tasks.base import Task, action, grasp_yaw, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite.pick_and_lift import CUBE_HALF, cube_xml

SPAWN_LOW, SPAWN_HIGH = (0.0, -0.26), (0.36, 0.26)
BLOCKS = ("block0", "block1", "block2")
VARIATIONS = 200
LEVEL_TOLERANCE = 0.02


def _sequences() -> tuple[np.ndarray, np.ndarray]:
  """(colours (200, 3) int, -1 past each sequence's end; lengths (200,)): variation v lists 1 + v % 3 colours,
  the first v % 20, the next two 1-10 and 2-15 places further round the colour list (so all distinct)."""
  v = np.arange(VARIATIONS)
  first, r = v % 20, v // 20
  second, third = (first + 1 + r) % 20, (first + 2 + r + r % 5) % 20
  lengths = 1 + v % 3
  seq = np.stack([first, second, third], axis=1)
  return np.where(np.arange(3)[None] < lengths[:, None], seq, -1), lengths


SEQUENCES, LENGTHS = _sequences()

_OPENERS = ("stack the {} block", "first place the {} block", "pick up and set down the {} block")
_JOINS = (". Then ", ", then ", " ", " and ")
_NEXT = ("stack the {} block on top of it", "place the {} block on top of the {} one", "add the {} cube")
_LISTINGS = ("Stack the {} blocks.", "Place the {} cubes on top of each other.",
             "Pick up and set down {} blocks on top of each other.", "Build a tall tower out of {} cubes.",
             "Arrange the {} blocks in a vertical stack on the table top.", "Set {} cubes on top of each other.")


@struct.dataclass
class TowerState:
  blocks: jax.Array   # (3, 3) cube centres at reset, in BLOCKS order (the listed ones first)
  yaws: jax.Array     # (3,)
  square: jax.Array   # (3,) target square centre on the table
  count: jax.Array    # () int32 blocks listed


@register
class Tower3(Task):
  name = "tower3"
  variation_count = VARIATIONS
  max_steps = 18

  def objects(self):
    return SceneObjects(
        worldbody="".join(cube_xml(b) for b in BLOCKS) + fixtures.marker_xml("square", "box", "0.0375 0.0375 0.0005"),
        graspables=tuple(Graspable(b, f"{b}_grasp") for b in BLOCKS))

  def setup(self, scene):
    super().setup(scene)
    self._qpos = [scene.joint_qpos(b) for b in BLOCKS]
    self._bodies = jnp.array([scene.body_id(b) for b in BLOCKS])

  def instructions(self, variation):
    v = self.check_variation(variation)
    names = [colors.COLOR_NAMES[c] for c in SEQUENCES[v, :LENGTHS[v]]]
    steps = []
    for k in range(5):   # five step-by-step sentences, each a different combination of the fork's phrases
      text = _OPENERS[k % 3].format(names[0])
      for i in range(1, len(names)):
        phrase = _NEXT[(k + i) % 3]
        text += _JOINS[(k + 2 * i) % 4] + (phrase.format(names[i], names[i - 1]) if "{} one" in phrase
                                            else phrase.format(names[i]))
      steps.append(text)
    listing = [form.format(", ".join(names)) for form in _LISTINGS]
    return tuple(dict.fromkeys(steps + listing))

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw, rng_col = jax.random.split(rng, 3)
    seq, count = jnp.asarray(SEQUENCES)[variation], jnp.asarray(LENGTHS)[variation]
    xy = placement.sample_separated(rng_xy, 4, SPAWN_LOW, SPAWN_HIGH, 0.1)
    square, cubes = jnp.append(xy[0], TABLE_Z + 0.0005), xy[1:]
    yaw = jax.random.uniform(rng_yaw, (3,), minval=-jnp.pi, maxval=jnp.pi)
    qpos = init.qpos
    for k, adr in enumerate(self._qpos):
      qpos = set_free_pose(qpos, adr, jnp.append(cubes[k], TABLE_Z + CUBE_HALF), transforms.yaw_quat(yaw[k]))
    spares = placement.sample_distinct(rng_col, 3, len(colors.COLOR_NAMES), seq)
    slot = jnp.arange(3)
    colour = jnp.where(slot < count, seq, spares[jnp.maximum(slot - count, 0)])
    rgba = init.geom_rgba.at[jnp.array([self.scene.geom_id(b) for b in BLOCKS]), :3].set(
        jnp.asarray(colors.COLOR_RGB)[colour])
    return init.replace(
        qpos=qpos, geom_rgba=rgba, body_pos=init.body_pos.at[self.scene.body_id("square")].set(square),
        task=TowerState(blocks=jnp.concatenate([cubes, jnp.full((3, 1), TABLE_Z + CUBE_HALF)], axis=1), yaws=yaw,
                        square=square, count=count.astype(jnp.int32)))

  def evaluate(self, d, episode):
    s = episode.task
    offset = d.xpos[self._bodies] - s.square
    level = (offset[:, 2] - CUBE_HALF) / (2 * CUBE_HALF)
    in_place = (jnp.all(jnp.abs(offset[:, :2]) <= 0.025, axis=1)
                & (jnp.abs(level - jnp.arange(3)) * 2 * CUBE_HALF <= LEVEL_TOLERANCE))
    listed = jnp.arange(3) < s.count
    return jnp.all(in_place | ~listed) & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    return self.stack_plan(episode, jnp.arange(3))

  def stack_plan(self, episode, order):
    """Stack the blocks `order` (3,) int (indices into BLOCKS), the first `count` of them, bottom up."""
    s = episode.task
    steps = []
    for k in range(3):
      # Rows past the listed count repeat the last block (the episode has ended by then), so every
      # variation's plan has the same shape.
      k_last = jnp.minimum(k, s.count - 1)
      block, yaw = s.blocks[order[k_last]], grasp_yaw(s.yaws[order[k_last]])
      place = s.square + jnp.array([0.0, 0.0, 1.0]) * (CUBE_HALF + 0.004 + 2 * CUBE_HALF * k_last)
      above = jnp.array([0.0, 0.0, 0.06])
      steps += [action(block + above, 1.0, yaw), action(block, 0.0, yaw), action(block + above, 0.0, yaw),
                action(place + above, 0.0, yaw), action(place, 1.0, yaw), action(place + above, 1.0, yaw)]
    return pad_plan(steps, self.max_steps)
