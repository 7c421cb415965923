"""stack_cups: stack the other two cups into the cup of the named colour (RLBench `stack_cups`).

Three free cups (as in pick_up_cup: tapered octagonal box rings that nest) resampled at least
18 cm apart without rotation; the base cup takes the variation's colour, the other two random
other colours. Variations: the 20 RLBench colours (the paper's table says "3x30"; RLBench has 20).
Success: both other cups stand in the cylinder (radius 2 cm, 10 cm tall) up from the base cup's
bottom, i.e. nested in it, and nothing is grasped.

The expert takes each of the two cups by a wall (the one nearer the base cup first), lifts it
22 cm, carries it over the base cup and lowers it in (the second one into the first), releasing it
5 mm above where it nests, then moves straight up before going for the next cup.
Differences from RLBench: cups stand farther apart (RLBench: 5 cm) so the outer finger never
touches a neighbour, and the scene keeps only the nearest 24 box pairs per substep. Cups meet
floor to floor only (their walls touch just the gripper, which keeps the contact pairs few): a
nested cup stands on the floor of the cup below, 8 mm higher, the walls of the two overlapping
by about 7 mm, where RLBench's thin walls nest deep.
"""

import jax
import jax.numpy as jnp
from flax import struct

from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import colors, placement
from mjx_instruct.tasks.base import Task, action, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite.pick_up_cup import NEST_STEP, cup_geom_names, cup_xml, rim_grasp

SPAWN_LOW, SPAWN_HIGH = (0.04, -0.24), (0.36, 0.24)
CUPS = ("base_cup", "cup1", "cup3")
LIFT = 0.22
ABOVE = 0.14   # carry height over the place pose: clear of the stack's rim
REGION_RADIUS, REGION_HEIGHT = 0.02, 0.10


@struct.dataclass
class CupsState:
  cups: jax.Array   # (3, 3) cup base centres at reset, in CUPS order


@register
class StackCups(Task):
  name = "stack_cups"
  variation_count = len(colors.COLOR_NAMES)
  max_steps = 11

  def objects(self):
    return SceneObjects(worldbody="".join(cup_xml(c, walls_touch_cups=False) for c in CUPS),
                        graspables=tuple(Graspable(c, f"{c}_grasp") for c in CUPS),
                        # Besides the hand on the held cup (up to 24 pairs, 14 of them nearer), the
                        # pairs that matter are floor on floor and floors on the table: the 24
                        # nearest keep them. Walls touch only the gripper, or the hand's pairs would
                        # crowd the floors out and a nested cup could sink through the one below.
                        max_geom_pairs=24)

  def setup(self, scene):
    super().setup(scene)
    self._qpos = [scene.joint_qpos(c) for c in CUPS]
    self._bodies = jnp.array([scene.body_id(c) for c in CUPS])
    self._geoms = [jnp.array([scene.geom_id(g) for g in cup_geom_names(c)]) for c in CUPS]

  def instructions(self, variation):
    c = colors.COLOR_NAMES[self.check_variation(variation)]
    return (f"stack the other cups on top of the {c} cup", "place two of the cups onto the odd cup out",
            f"put the remaining two cups on top of the {c} cup", f"pick up and set the cups down into the {c} cup",
            f"create a stack of cups with the {c} cup as its base",
            f"keeping the {c} cup on the table, stack the other two onto it")

  def sample(self, rng, variation, init):
    rng_xy, rng_col = jax.random.split(rng)
    xy = placement.sample_separated(rng_xy, len(CUPS), SPAWN_LOW, SPAWN_HIGH, 0.18)
    cups = jnp.concatenate([xy, jnp.full((len(CUPS), 1), TABLE_Z)], axis=1)
    qpos = init.qpos
    for k, adr in enumerate(self._qpos):
      qpos = set_free_pose(qpos, adr, cups[k], jnp.array([1.0, 0.0, 0.0, 0.0]))
    others = placement.sample_distinct(rng_col, 2, len(colors.COLOR_NAMES), variation)
    rgb = jnp.asarray(colors.COLOR_RGB)[jnp.concatenate([variation[None], others])]
    rgba = init.geom_rgba
    for k, geoms in enumerate(self._geoms):
      rgba = rgba.at[geoms, :3].set(rgb[k])
    return init.replace(qpos=qpos, geom_rgba=rgba, task=CupsState(cups=cups))

  def evaluate(self, d, episode):
    base = d.xpos[self._bodies[0]]
    offset = d.xpos[self._bodies[1:]] - base
    nested = ((jnp.linalg.norm(offset[:, :2], axis=-1) < REGION_RADIUS)
              & (offset[:, 2] >= 0) & (offset[:, 2] <= REGION_HEIGHT))
    return jnp.all(nested) & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    cups = episode.task.cups
    # The two cups differ only in random colours that the instruction does not name.
    others = cups[1:][placement.nearest_first(cups[1:], cups[0])]
    steps = []
    for level, cup in enumerate(others, start=1):
      grasp, yaw = rim_grasp(cup, jnp.float32(0.0), cups[0])
      # Where the TCP holds the cup when it nests `level` steps up in the base cup, 5 mm higher.
      place = grasp - cup + cups[0] + jnp.array([0.0, 0.0, level * NEST_STEP + 0.005])
      steps += [action(grasp + jnp.array([0.0, 0.0, 0.06]), 1.0, yaw), action(grasp, 0.0, yaw),
                action(grasp + jnp.array([0.0, 0.0, LIFT]), 0.0, yaw),
                action(place + jnp.array([0.0, 0.0, ABOVE]), 0.0, yaw), action(place, 1.0, yaw),
                # Straight up before moving on: the open fingers still straddle the wall.
                action(place + jnp.array([0.0, 0.0, ABOVE]), 1.0, yaw)]
    return pad_plan(steps[:-1], self.max_steps)
