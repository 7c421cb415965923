"""pick_and_lift_small: grasp the named small shape and lift it into the target cube (RLBench `pick_and_lift_small`).

Five small blue shapes, a cube (2.1 cm), a cylinder (2.3 cm across, 2.1 cm tall), a triangular
prism (2.3 cm sides, 2 cm tall), a star and a moon (about 2.7 x 2.7 x 1.8 cm), resampled at
least 10 cm apart with random yaw; a translucent 5 cm target cube floats 21-26 cm above a random
spot of the same plane. Variations: which shape (5). Success: that shape is grasped and its
centre is inside the target cube.

Differences from RLBench: each shape collides as one box fitted to its body (MJX-JAX has no
cylinder-box collisions, and one box per shape keeps the contact pairs few; the scene keeps the
nearest 12 box pairs per substep); its look is drawn from one to three primitives (the star as
two squares at 45 degrees, the prism as three boxes, the moon as a three-box arc). The shapes
stay inside the trimmed workspace.
"""

import abc

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import fixtures, placement
from mjx_instruct.tasks.base import Task, action, grasp_yaw, pad_plan, set_free_pose
from mjx_instruct.tasks.registry import register

SPAWN_LOW, SPAWN_HIGH = (0.02, -0.26), (0.36, 0.26)
SHAPES = ("cube", "cylinder", "triangular prism", "star", "moon")
BODIES = tuple(s.replace(" ", "_") for s in SHAPES)
# Half sizes of each shape's collision box; the last entry is also its half height.
PROXY_HALF = {"cube": (0.0105, 0.0105, 0.0105), "cylinder": (0.0105, 0.0105, 0.0105),
              "triangular_prism": (0.0085, 0.0075, 0.01), "star": (0.0095, 0.0095, 0.009),
              "moon": (0.007, 0.0115, 0.009)}
BLUE = "0 0 1 1"
GRASP_HEIGHT = 0.012   # TCP above the table when grasping: fingertips stay 3 mm clear of it
TARGET_HALF = 0.025


def _box(size, pos=(0.0, 0.0, 0.0), yaw=0.0, name="") -> str:
  named = f'name="{name}" ' if name else ""
  return (f'<geom {named}type="box" size="{size[0]:.5f} {size[1]:.5f} {size[2]:.5f}" '
          f'pos="{pos[0]:.5f} {pos[1]:.5f} {pos[2]:.5f}" euler="0 0 {yaw:.5f}" rgba="{BLUE}" '
          f'{collision_attrs("visual")}/>')


def _looks(body: str) -> str:
  """Visual-only geoms of a shape, in its body frame (origin at the collision box centre)."""
  h = PROXY_HALF[body][2]
  if body == "cylinder":
    return f'<geom type="cylinder" size="0.0115 {h}" rgba="{BLUE}" {collision_attrs("visual")}/>'
  if body == "triangular_prism":
    side = 0.023
    inradius = side / (2 * np.sqrt(3))
    # Three slabs, each lying against one side and reaching the centroid, together cover the triangle.
    width = side - inradius / np.tan(np.pi / 3)
    return "".join(
        _box((inradius / 2, width / 2, h), (inradius / 2 * np.cos(a), inradius / 2 * np.sin(a), 0.0), a)
        for a in (-np.pi / 2, np.pi / 6, 5 * np.pi / 6))
  if body == "star":
    return _box((0.0095, 0.0095, h), yaw=np.pi / 4)
  if body == "moon":
    radius, centre = 0.011, 0.005  # an arc round (centre, 0), open towards +x
    return "".join(
        _box((0.0035, 0.0075, h), (centre + radius * np.cos(a), radius * np.sin(a), 0.0), a)
        for a in (np.radians(115), np.pi, np.radians(245)))
  return ""


def shape_xml(body: str) -> str:
  half = PROXY_HALF[body]
  # The cube and the star show their collision box; the others draw it in group 3 (hidden).
  shown = body in ("cube", "star")
  proxy = (f'<geom name="{body}" type="box" size="{half[0]} {half[1]} {half[2]}" mass="0.02" '
           f'rgba="{BLUE if shown else "0 0 0 0"}" group="{0 if shown else 3}" friction="1 0.01 0.001" '
           f'{collision_attrs("object")}/>')
  return (f'<body name="{body}" pos="0 0 {TABLE_Z + half[2]}"><freejoint name="{body}"/>{proxy}{_looks(body)}'
          f'<site name="{body}_grasp" size="0.004" rgba="0 0 0 0" group="4"/></body>')


@struct.dataclass
class SmallState:
  shapes: jax.Array   # (5, 3) shape centres at reset, in SHAPES order
  yaws: jax.Array     # (5,)
  goal: jax.Array     # (3,) target cube centre


class ShapesTask(Task):
  """The five small shapes on the table (one variation per shape), beside the task's own `fixture_xml()`.
  Shared with `place_shape_in_shape_sorter`."""
  variation_count = len(SHAPES)

  @abc.abstractmethod
  def fixture_xml(self) -> str:
    """MJCF of what the task adds beside the shapes."""

  def objects(self):
    return SceneObjects(worldbody=self.fixture_xml() + "".join(shape_xml(b) for b in BODIES),
                        graspables=tuple(Graspable(b, f"{b}_grasp") for b in BODIES), max_geom_pairs=12)

  def setup(self, scene):
    super().setup(scene)
    self._qpos = [scene.joint_qpos(b) for b in BODIES]
    self._bodies = jnp.array([scene.body_id(b) for b in BODIES])

  def place_shapes(self, rng, init, low, high, min_distance: float):
    """(qpos, centres (5, 3), yaws (5,)): the shapes at random spots of the box [low, high] (xy), at least
    `min_distance` apart, with random yaws."""
    rng_xy, rng_yaw = jax.random.split(rng)
    xy = placement.sample_separated(rng_xy, len(BODIES), low, high, min_distance)
    yaw = jax.random.uniform(rng_yaw, (len(BODIES),), minval=-jnp.pi, maxval=jnp.pi)
    z = TABLE_Z + jnp.array([PROXY_HALF[b][2] for b in BODIES])
    centres = jnp.concatenate([xy, z[:, None]], axis=1)
    qpos = init.qpos
    for k, adr in enumerate(self._qpos):
      qpos = set_free_pose(qpos, adr, centres[k], transforms.yaw_quat(yaw[k]))
    return qpos, centres, yaw


@register
class PickAndLiftSmall(ShapesTask):
  name = "pick_and_lift_small"
  max_steps = 6

  def fixture_xml(self):
    return fixtures.marker_xml("goal", "box", f"{TARGET_HALF} {TARGET_HALF} {TARGET_HALF}", "1 0 0 0.3")

  def instructions(self, variation):
    s = SHAPES[self.check_variation(variation)]
    return (f"pick up the {s} and lift it up to the target", f"grasp the blue {s} to the target",
            f"lift the blue {s} up to the target")

  def sample(self, rng, variation, init):
    rng_shapes, rng_goal, rng_h = jax.random.split(rng, 3)
    qpos, centres, yaw = self.place_shapes(rng_shapes, init, SPAWN_LOW, SPAWN_HIGH, 0.1)
    goal_xy = jax.random.uniform(rng_goal, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH))
    goal = jnp.append(goal_xy, TABLE_Z + jax.random.uniform(rng_h, (), minval=0.21, maxval=0.26))
    return init.replace(qpos=qpos, body_pos=init.body_pos.at[self.scene.body_id("goal")].set(goal),
                        task=SmallState(shapes=centres, yaws=yaw, goal=goal))

  def evaluate(self, d, episode):
    body = self._bodies[episode.variation]
    held = self.attached_body(d) == body
    in_goal = jnp.all(jnp.abs(d.xpos[body] - episode.task.goal) <= TARGET_HALF)
    return held & in_goal, episode

  def expert(self, episode):
    s = episode.task
    shape, yaw = s.shapes[episode.variation], grasp_yaw(s.yaws[episode.variation])
    grasp = shape.at[2].set(TABLE_Z + GRASP_HEIGHT)
    up = jnp.array([0.0, 0.0, 0.04])
    # The shape hangs below the TCP by what separated them at the grasp: put its centre at the goal's.
    place = s.goal.at[2].add(grasp[2] - shape[2])
    return pad_plan([action(grasp + up, 1.0, yaw), action(grasp, 0.0, yaw), action(grasp + up, 0.0, yaw),
                     action(place, 0.0, yaw)], self.max_steps)
