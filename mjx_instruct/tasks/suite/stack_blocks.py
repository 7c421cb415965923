"""stack_blocks: stack n cubes of the named colour on the target square (RLBench `stack_blocks`).

Four target cubes and four distractors (5 cm) around a 7.5 cm target square, resampled at least
10 cm apart; all distractors share one random other colour. Variations: 20 colours x n in {2, 3, 4}
= 60, as RLBench (the paper's table says 90). Success: at least n target cubes in the column
(+-2.5 cm, up to 20 cm) above the square, and nothing grasped. The expert stacks the target cubes
nearest the square first; RLBench's takes them in index order, which the images do not show.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import colors, fixtures, placement
from mjx_instruct.tasks.base import Task, action, grasp_yaw, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite.pick_and_lift import CUBE_HALF, cube_xml

SPAWN_LOW, SPAWN_HIGH = (0.0, -0.28), (0.38, 0.28)
TARGETS = tuple(f"target{k}" for k in range(4))
DISTRACTORS = tuple(f"distractor{k}" for k in range(4))
STACK_SIZES = (2, 3, 4)


@struct.dataclass
class StackState:
  blocks: jax.Array     # (4, 3) target cube centres at reset, nearest the square first
  yaws: jax.Array       # (4,) their yaws, in the same order
  square: jax.Array     # (3,) target square centre on the table
  count: jax.Array      # () int32 blocks to stack


@register
class StackBlocks(Task):
  name = "stack_blocks"
  variation_count = len(colors.COLOR_NAMES) * len(STACK_SIZES)
  max_steps = 24

  def objects(self):
    cubes = TARGETS + DISTRACTORS
    return SceneObjects(
        worldbody="".join(cube_xml(c) for c in cubes) + fixtures.marker_xml("square", "box", "0.0375 0.0375 0.0005"),
        graspables=tuple(Graspable(c, f"{c}_grasp") for c in cubes),
        # Of the 8 x 7 / 2 + 8 x 4 box pairs only those of resting cubes, the stack and the cube in
        # hand are ever close; 24 covers them and keeps the constraint solve small.
        max_geom_pairs=24)

  def setup(self, scene):
    super().setup(scene)
    self._qpos = [scene.joint_qpos(c) for c in TARGETS + DISTRACTORS]
    self._targets = jnp.array([scene.body_id(c) for c in TARGETS])

  @staticmethod
  def _split(variation):
    return variation % len(colors.COLOR_NAMES), variation // len(colors.COLOR_NAMES)

  def instructions(self, variation):
    colour, size = self._split(self.check_variation(variation))
    c, n = colors.COLOR_NAMES[colour], STACK_SIZES[size]
    return (f"stack {n} {c} blocks", f"place {n} of the {c} cubes on top of each other",
            f"pick up and set down {n} {c} blocks on top of each other", f"build a tall tower out of {n} {c} cubes",
            f"arrange {n} {c} blocks in a vertical stack on the table top", f"set {n} {c} cubes on top of each other")

  def tuned_instructions(self, variation, style):
    """The paper's Table 4 templates, for cubes and for blocks."""
    colour, size = self._split(self.check_variation(variation))
    c, n = colors.COLOR_NAMES[colour], STACK_SIZES[size]
    def text(item):
      more = f", then move the white gripper to pick another {c} {item} and place it onto the {c} {item} stack"
      return (f"choose a {c} {item} as the stack base, then pick another {c} {item} and place it onto the {c} {item} "
              f"stack{more if style == 'tuned_long' else ''}, repeat until the stack has {n} {c} {item}s")
    return text("cube"), text("block")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw, rng_col = jax.random.split(rng, 3)
    colour, size = self._split(variation)
    xy = placement.sample_separated(rng_xy, 9, SPAWN_LOW, SPAWN_HIGH, 0.1)
    square, cubes = xy[0], xy[1:]
    yaw = jax.random.uniform(rng_yaw, (8,), minval=-jnp.pi, maxval=jnp.pi)
    qpos = init.qpos
    for k, adr in enumerate(self._qpos):
      qpos = set_free_pose(qpos, adr, jnp.append(cubes[k], TABLE_Z + CUBE_HALF), transforms.yaw_quat(yaw[k]))
    distractor = placement.sample_distinct(rng_col, 1, len(colors.COLOR_NAMES), colour)[0]
    rgb = jnp.asarray(colors.COLOR_RGB)[jnp.array([colour] * 4 + [distractor] * 4)]
    rgba = init.geom_rgba.at[jnp.array([self.scene.geom_id(c) for c in TARGETS + DISTRACTORS]), :3].set(rgb)
    square3 = jnp.append(square, TABLE_Z + 0.0005)
    order = placement.nearest_first(cubes[:4], square)  # the four target cubes look alike
    return init.replace(
        qpos=qpos, geom_rgba=rgba, body_pos=init.body_pos.at[self.scene.body_id("square")].set(square3),
        task=StackState(blocks=jnp.concatenate([cubes[order], jnp.full((4, 1), TABLE_Z + CUBE_HALF)], axis=1),
                        yaws=yaw[order], square=square3, count=jnp.asarray(STACK_SIZES)[size].astype(jnp.int32)))

  def evaluate(self, d, episode):
    s = episode.task
    offset = d.xpos[self._targets] - s.square
    in_column = jnp.all(jnp.abs(offset[:, :2]) <= 0.025, axis=1) & (offset[:, 2] > 0) & (offset[:, 2] < 0.2)
    nothing_held = self.attached_body(d) < 0
    return (jnp.sum(in_column) >= s.count) & nothing_held, episode

  def expert(self, episode):
    s = episode.task
    steps = []
    for k in range(len(TARGETS)):
      # Rows past the requested count repeat the last block (the episode has ended by then), so
      # every variation's plan has the same shape.
      level = jnp.minimum(k, s.count - 1)
      block, yaw = s.blocks[level], grasp_yaw(s.yaws[level])
      place = s.square + jnp.array([0.0, 0.0, CUBE_HALF + 0.004]) + jnp.array([0.0, 0.0, 2 * CUBE_HALF]) * level
      # Every move between the stack and a block runs 6 cm above this block's place on the stack:
      # at a block's own height above the table, the hand (or the block it carries) would sweep
      # through a stack of two or more.
      travel = place[2] + 0.06
      over_block, over_place = block.at[2].set(travel), place.at[2].set(travel)
      steps += [action(over_block, 1.0, yaw), action(block, 0.0, yaw), action(over_block, 0.0, yaw),
                action(over_place, 0.0, yaw), action(place, 1.0, yaw), action(over_place, 1.0, yaw)]
    return pad_plan(steps, self.max_steps)
