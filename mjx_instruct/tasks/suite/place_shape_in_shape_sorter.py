"""place_shape_in_shape_sorter: drop the named shape into the shape sorter (RLBench `place_shape_in_shape_sorter`).

A static shape sorter (10 x 10 cm box, top plate at 8.3 cm) with five holes in its top, placed at
a random spot with a yaw of +-15 degrees; the five small shapes of `pick_and_lift_small` (cube,
cylinder, triangular prism, star, moon) resampled at least 8 cm apart with random yaw on a
16 x 40 cm plane in front of it. Variations: which shape (5). Success: that shape is inside the
sorter's interior region (8 x 8 x 5 cm above its floor).

The expert grasps the shape top-down, carries it 5 cm above its own hole turned to the sorter's
yaw, lowers it 5 mm into the hole and lets go; the shape falls onto the sorter's floor.
Differences from RLBench: the holes are 2.6 cm squares (RLBench's follow each shape's outline),
since every shape collides as the one box of `pick_and_lift_small`; the top plate is ten boxes
around them. The plate and the floor touch free objects only, so the gripper passes through
them; the box's walls are drawn only. The scene keeps the 12 nearest box pairs per substep.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks.base import action, grasp_yaw, pad_plan, place_body
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite.pick_and_lift_small import GRASP_HEIGHT, SHAPES, ShapesTask

SORTER_HALF = 0.05
PLATE_TOP, PLATE_HALF = 0.083, 0.003
HOLE_HALF = 0.013
# Hole centres in the sorter frame, in SHAPES order: three in the back row, two in the front one.
HOLES = ((-0.032, 0.025), (0.0, 0.025), (-0.02, -0.025), (0.032, 0.025), (0.02, -0.025))
SORTER_LOW, SORTER_HIGH = (0.28, -0.05), (0.32, 0.05)
MAX_SORTER_YAW = np.pi / 12
SPAWN_LOW, SPAWN_HIGH = (0.02, -0.2), (0.18, 0.2)
INSERT_DEPTH = 0.005        # shape bottom below the plate top when let go
REGION_HALF, REGION_HEIGHT = 0.04, 0.05
# Static parts that only free objects touch: their contype matches nothing, their conaffinity the objects'.
_OBJECTS_ONLY = f'contype="0" conaffinity="{CONTYPE["object"]}"'
_WOOD = 'rgba="0.9 0.62 0.25 1"'


def _plate_boxes():
  """(x0, x1, y0, y1) rectangles covering the top plate around the holes, sorter frame."""
  s, h = SORTER_HALF, HOLE_HALF
  rows = sorted({y for _, y in HOLES})
  boxes, y_edges = [], [-s]
  for y in rows:
    xs = sorted(x for x, yy in HOLES if yy == y)
    edges = [-s] + [e for x in xs for e in (x - h, x + h)] + [s]
    boxes += [(edges[i], edges[i + 1], y - h, y + h) for i in range(0, len(edges), 2) if edges[i + 1] > edges[i]]
    y_edges += [y - h, y + h]
  y_edges.append(s)
  boxes += [(-s, s, y_edges[i], y_edges[i + 1]) for i in range(0, len(y_edges), 2)]
  return boxes


def _sorter_xml() -> str:
  vis, s = collision_attrs("visual"), SORTER_HALF
  wall_h = (PLATE_TOP - 2 * PLATE_HALF) / 2
  walls = "".join(
      f'<geom type="box" size="{sx} {sy} {wall_h}" pos="{x} {y} {wall_h}" {_WOOD} {vis}/>'
      for (sx, sy), (x, y) in (((0.003, s), (s - 0.003, 0)), ((0.003, s), (-s + 0.003, 0)),
                               ((s, 0.003), (0, s - 0.003)), ((s, 0.003), (0, -s + 0.003))))
  plate = "".join(
      f'<geom type="box" size="{(x1 - x0) / 2:.4f} {(y1 - y0) / 2:.4f} {PLATE_HALF}" '
      f'pos="{(x0 + x1) / 2:.4f} {(y0 + y1) / 2:.4f} {PLATE_TOP - PLATE_HALF}" {_WOOD} {_OBJECTS_ONLY}/>'
      for x0, x1, y0, y1 in _plate_boxes())
  floor = f'<geom type="box" size="{s} {s} 0.0025" pos="0 0 0.0025" rgba="0.3 0.2 0.1 1" {_OBJECTS_ONLY}/>'
  return f'<body name="sorter" pos="0.3 0 {TABLE_Z}">{walls}{plate}{floor}</body>'


@struct.dataclass
class SorterState:
  shapes: jax.Array    # (5, 3) shape centres at reset, in SHAPES order
  yaws: jax.Array      # (5,)
  sorter: jax.Array    # (3,) sorter origin on the table
  sorter_yaw: jax.Array  # ()


@register
class PlaceShapeInShapeSorter(ShapesTask):
  name = "place_shape_in_shape_sorter"
  max_steps = 4

  def fixture_xml(self):
    return _sorter_xml()

  def instructions(self, variation):
    s = SHAPES[self.check_variation(variation)]
    return (f"put the {s} in the shape sorter", f"pick up the {s} and put it in the sorter",
            f"place the {s} into its slot in the shape sorter", f"slot the {s} into the shape sorter")

  def sample(self, rng, variation, init):
    rng_shapes, rng_sorter, rng_sorter_yaw = jax.random.split(rng, 3)
    qpos, centres, yaw = self.place_shapes(rng_shapes, init, SPAWN_LOW, SPAWN_HIGH, 0.08)
    sorter_xy = jax.random.uniform(rng_sorter, (2,), minval=jnp.array(SORTER_LOW), maxval=jnp.array(SORTER_HIGH))
    sorter_yaw = jax.random.uniform(rng_sorter_yaw, (), minval=-MAX_SORTER_YAW, maxval=MAX_SORTER_YAW)
    sorter = jnp.append(sorter_xy, TABLE_Z)
    episode = place_body(init.replace(qpos=qpos), self.scene.body_id("sorter"), sorter, transforms.yaw_quat(sorter_yaw))
    return episode.replace(task=SorterState(shapes=centres, yaws=yaw, sorter=sorter, sorter_yaw=sorter_yaw))

  def evaluate(self, d, episode):
    s = episode.task
    local = transforms.to_yaw_frame(s.sorter, s.sorter_yaw, d.xpos[self._bodies[episode.variation]])
    inside = jnp.all(jnp.abs(local[:2]) <= REGION_HALF) & (local[2] >= 0.0) & (local[2] <= REGION_HEIGHT)
    return inside, episode

  def expert(self, episode):
    s = episode.task
    v = episode.variation
    shape, yaw = s.shapes[v], grasp_yaw(s.yaws[v])
    grasp = shape.at[2].set(TABLE_Z + GRASP_HEIGHT)
    hole = transforms.from_yaw_frame(s.sorter, s.sorter_yaw, jnp.append(jnp.asarray(HOLES)[v], 0.0))
    # The shape hangs from the TCP as it was grasped, its bottom (GRASP_HEIGHT - its centre height
    # + its half height) = GRASP_HEIGHT below the TCP; its yaw is the hand's modulo 90 degrees.
    drop = hole.at[2].set(TABLE_Z + PLATE_TOP - INSERT_DEPTH + GRASP_HEIGHT)
    place_yaw = grasp_yaw(s.sorter_yaw)
    return pad_plan([action(grasp + jnp.array([0.0, 0.0, 0.04]), 1.0, yaw), action(grasp, 0.0, yaw),
                     action(drop + jnp.array([0.0, 0.0, 0.05]), 0.0, place_yaw), action(drop, 1.0, place_yaw)],
                    self.max_steps)
