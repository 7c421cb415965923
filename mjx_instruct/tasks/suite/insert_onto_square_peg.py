"""insert_onto_square_peg: put the square ring onto the peg of the named colour (RLBench `insert_onto_square_peg`).

A static base (40 x 10 x 2 cm) with three square pegs (2.5 x 2.5 x 12 cm) 12.5 cm apart, placed in
front of the robot at a random spot with a yaw of +-15 degrees; a free square ring (5 x 5 x 1 cm
frame of 1 cm bars around a 3 cm hole, 20 g) resampled on a 14 x 40 cm plane in front of it with
a random yaw. Variations: 20 colours; the target peg is one of the three at random, the other
two take two other colours. Success: the ring is around the chosen peg's lower part: its centre
within 1 cm of the peg's axis and less than 6 cm above the table.

The expert grasps the ring across its outer width (the fingers outside the frame), carries it
over the chosen peg turned to the peg's yaw (2.5 mm clearance per side), lowers it until the
peg is 2.5 cm inside the hole and lets go; the ring drops down the peg onto the base.
Differences from RLBench: the base and the pegs touch free objects only (an extra contact bit),
so the gripper passes through them; the scene keeps the 10 nearest box pairs per substep.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONAFFINITY, CONTYPE
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import colors, placement
from mjx_instruct.tasks.base import Task, action, grasp_yaw, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

BASE_HALF = (0.05, 0.2, 0.01)
PEG_HALF, PEG_HEIGHT = 0.0125, 0.12
PEG_SPACING = 0.125
PEG_TOP = 2 * BASE_HALF[2] + PEG_HEIGHT       # above the table
RING_HALF, BAR_HALF = 0.025, 0.005             # outer half width, half bar width (= half thickness)
GRASP_HEIGHT = 0.012                           # TCP above the table when grasping: fingertips stay clear of it
INSERT_DEPTH = 0.025                           # peg inside the hole when the ring is let go
BASE_LOW, BASE_HIGH = (0.27, -0.04), (0.31, 0.04)
MAX_BASE_YAW = np.pi / 12
RING_LOW, RING_HIGH = (0.0, -0.2), (0.14, 0.2)
SUCCESS_RADIUS, SUCCESS_HEIGHT = 0.01, 0.06
_FIXTURE_BIT = 16
_FIXTURE = f'contype="{_FIXTURE_BIT}" conaffinity="0"'


def _base_xml() -> str:
  bx, by, bz = BASE_HALF
  pegs = "".join(
      f'<geom name="peg{k}" type="box" size="{PEG_HALF} {PEG_HALF} {PEG_HEIGHT / 2}" '
      f'pos="0 {(k - 1) * PEG_SPACING} {2 * bz + PEG_HEIGHT / 2}" rgba="1 1 1 1" {_FIXTURE}/>' for k in range(3))
  return (f'<body name="peg_base" pos="0.3 0 {TABLE_Z}">'
          f'<geom type="box" size="{bx} {by} {bz}" pos="0 0 {bz}" rgba="0.45 0.3 0.2 1" {_FIXTURE}/>{pegs}</body>')


def _ring_xml() -> str:
  collides = f'contype="{CONTYPE["object"]}" conaffinity="{CONAFFINITY["object"] | _FIXTURE_BIT}"'
  r, b = RING_HALF, BAR_HALF
  bars = [((b, r, b), (r - b, 0)), ((b, r, b), (-(r - b), 0)),
          ((r - 2 * b, b, b), (0, r - b)), ((r - 2 * b, b, b), (0, -(r - b)))]
  geoms = "".join(
      f'<geom type="box" size="{sx} {sy} {sz}" pos="{x} {y} 0" mass="0.005" rgba="0.85 0.85 0.8 1" '
      f'friction="1 0.01 0.001" {collides}/>' for (sx, sy, sz), (x, y) in bars)
  return (f'<body name="ring" pos="0 0 {TABLE_Z + b}"><freejoint name="ring"/>{geoms}'
          f'<site name="ring_grasp" size="0.004" rgba="0 0 0 0" group="4"/></body>')


@struct.dataclass
class PegState:
  ring: jax.Array       # (3,) ring centre at reset
  ring_yaw: jax.Array   # ()
  pegs: jax.Array       # (3, 3) peg axis points on the base top, world frame
  base_yaw: jax.Array   # ()
  target: jax.Array     # () int32 index of the target peg


@register
class InsertOntoSquarePeg(Task):
  name = "insert_onto_square_peg"
  variation_count = 20
  max_steps = 4

  def objects(self):
    return SceneObjects(worldbody=_base_xml() + _ring_xml(), graspables=(Graspable("ring", "ring_grasp"),),
                        max_geom_pairs=10)

  def setup(self, scene):
    super().setup(scene)
    self._ring = scene.body_id("ring")
    self._ring_qpos = scene.joint_qpos("ring")
    self._peg_geoms = jnp.array([scene.geom_id(f"peg{k}") for k in range(3)])

  def instructions(self, variation):
    c = colors.COLOR_NAMES[self.check_variation(variation)]
    return (f"put the ring on the {c} spoke", f"slide the ring onto the {c} colored spoke",
            f"place the ring onto the {c} spoke")

  def sample(self, rng, variation, init):
    rng_base, rng_yaw, rng_ring, rng_ring_yaw, rng_target, rng_col = jax.random.split(rng, 6)
    base_xy = jax.random.uniform(rng_base, (2,), minval=jnp.array(BASE_LOW), maxval=jnp.array(BASE_HIGH))
    base_yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_BASE_YAW, maxval=MAX_BASE_YAW)
    base = jnp.append(base_xy, TABLE_Z)
    quat = transforms.yaw_quat(base_yaw)
    offsets = jnp.stack([jnp.array([0.0, (k - 1) * PEG_SPACING, 2 * BASE_HALF[2]]) for k in range(3)])
    pegs = base + transforms.quat_rotate(quat[None], offsets)
    ring_xy = jax.random.uniform(rng_ring, (2,), minval=jnp.array(RING_LOW), maxval=jnp.array(RING_HIGH))
    ring = jnp.append(ring_xy, TABLE_Z + BAR_HALF)
    ring_yaw = jax.random.uniform(rng_ring_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
    target = jax.random.randint(rng_target, (), 0, 3)
    others = placement.sample_distinct(rng_col, 2, len(colors.COLOR_NAMES), variation)
    # The target peg takes the variation's colour, the other two (in peg order) the distractors'.
    rank = jnp.arange(3) - (jnp.arange(3) > target)
    index = jnp.where(jnp.arange(3) == target, variation, others[jnp.clip(rank, 0, 1)])
    rgba = init.geom_rgba.at[self._peg_geoms, :3].set(jnp.asarray(colors.COLOR_RGB)[index])
    episode = place_body(init, self.scene.body_id("peg_base"), base, quat)
    qpos = set_free_pose(episode.qpos, self._ring_qpos, ring, transforms.yaw_quat(ring_yaw))
    return episode.replace(qpos=qpos, geom_rgba=rgba, task=PegState(
        ring=ring, ring_yaw=ring_yaw, pegs=pegs, base_yaw=base_yaw, target=target.astype(jnp.int32)))

  def evaluate(self, d, episode):
    ring = d.xpos[self._ring]
    peg = episode.task.pegs[episode.task.target]
    around = jnp.linalg.norm(ring[:2] - peg[:2]) < SUCCESS_RADIUS
    low = ring[2] - TABLE_Z < SUCCESS_HEIGHT
    return around & low, episode

  def expert(self, episode):
    s = episode.task
    grasp = s.ring.at[2].set(TABLE_Z + GRASP_HEIGHT)
    # The ring keeps its pose in the hand; the hand yaw is congruent to the ring's modulo 90
    # degrees, so turning the hand to the peg's folded yaw lines the hole up with the peg.
    place_yaw = grasp_yaw(s.base_yaw)
    lift = GRASP_HEIGHT - BAR_HALF  # TCP above the ring centre
    peg = s.pegs[s.target]
    above = peg.at[2].set(TABLE_Z + PEG_TOP + 0.05 + lift)
    inserted = peg.at[2].set(TABLE_Z + PEG_TOP - INSERT_DEPTH + lift)
    yaw = grasp_yaw(s.ring_yaw)
    return pad_plan([action(grasp + jnp.array([0.0, 0.0, 0.05]), 1.0, yaw), action(grasp, 0.0, yaw),
                     action(above, 0.0, place_yaw), action(inserted, 1.0, place_yaw)], self.max_steps)
