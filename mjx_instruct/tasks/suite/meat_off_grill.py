"""meat_off_grill: take the chicken or the steak off the grill and put it down beside it (RLBench
`meat_off_grill`; its scene model is not public, so this follows the task definition).

A static grill (30 x 36 x 12 cm body, a grate on top at 14 cm: its bars are drawn, one thin box
carries objects and lets the gripper through) with a random spot and a yaw of +-20 degrees. On the
grate lie a chicken leg (a 4.4 cm thick capsule of meat, with a drawn bone) and a steak (9 x 6 x 2 cm
box), in random order across the grate, jittered. A side area (16 x 16 cm, drawn) lies on the table
beside the grill, on the side nearer the workspace centre line. Variations: 2 (chicken, steak).
The expert grasps the meat top-down across its narrow side, lifts it, carries it over the side area
and lets go 1 cm above the table. Success: the chosen meat's centre is over the side area (within
8 cm of its centre, at most 4 cm above the table), and nothing is grasped.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import OBJECT, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

MEATS = ("chicken", "steak")
GRILL_HALF = np.array([0.15, 0.18])   # body footprint
GRATE_TOP = 0.14
MEAT_REST = {"chicken": 0.022, "steak": 0.01}   # centre above the surface it lies on
SPAWN_LOW, SPAWN_HIGH = (0.16, -0.1), (0.24, 0.1)  # grill centre
MAX_YAW = np.radians(20.0)
SIDE_OFFSET = 0.27                    # side area centre from the grill centre, along the grill's y
AREA_HALF = 0.08
LIFT = 0.12                           # carry height above the grate
RELEASE = 0.01                        # meat underside above the surface when the gripper lets go


def grill_xml() -> str:
  """The grill (body `grill`, origin at its base centre) with the grate's collision box `grate`."""
  vis = collision_attrs("visual")
  hx, hy = GRILL_HALF
  bars = "".join(f'<geom type="box" size="{hx - 0.01} 0.004 0.004" pos="0 {y:.3f} {GRATE_TOP - 0.004}" '
                 f'rgba="0.15 0.15 0.15 1" {vis}/>' for y in np.linspace(-hy + 0.03, hy - 0.03, 7))
  return (f'<body name="grill" pos="0.2 0 {TABLE_Z}">'
          f'<geom type="box" size="{hx} {hy} 0.06" pos="0 0 0.06" rgba="0.55 0.1 0.08 1" {vis}/>'
          f'<geom type="box" size="{hx} 0.008 0.01" pos="0 {hy - 0.008} {GRATE_TOP - 0.01}" rgba="0.2 0.2 0.2 1" {vis}/>'
          f'<geom type="box" size="{hx} 0.008 0.01" pos="0 {-hy + 0.008} {GRATE_TOP - 0.01}" rgba="0.2 0.2 0.2 1" {vis}/>'
          f'{bars}'
          f'<geom name="grate" type="box" size="{hx - 0.01} {hy - 0.01} 0.005" pos="0 0 {GRATE_TOP - 0.005}" '
          f'rgba="0 0 0 0" group="3" contype="0" conaffinity="{OBJECT}"/>'
          f'</body>')


def meats_xml() -> str:
  """The chicken leg (meat capsule along x, drawn bone) and the steak, free bodies with grasp sites at their centres."""
  obj, vis = collision_attrs("object"), collision_attrs("visual")
  r = MEAT_REST["chicken"]
  chicken = (f'<body name="chicken" pos="0 0 {TABLE_Z + 0.5}"><freejoint name="chicken"/>'
             f'<geom name="chicken" type="capsule" size="{r} 0.025" fromto="-0.035 0 0 0.015 0 0" mass="0.15" '
             f'rgba="0.8 0.55 0.3 1" friction="1 0.01 0.001" {obj}/>'
             f'<geom type="capsule" size="0.007" fromto="0.03 0 -0.01 0.065 0 -0.01" rgba="0.95 0.92 0.85 1" {vis}/>'
             f'<geom type="sphere" size="0.011" pos="0.07 0 -0.01" rgba="0.95 0.92 0.85 1" {vis}/>'
             f'<site name="chicken_grasp" size="0.005" rgba="0 0 0 0" group="4"/></body>')
  h = MEAT_REST["steak"]
  steak = (f'<body name="steak" pos="0 0 {TABLE_Z + 0.6}"><freejoint name="steak"/>'
           f'<geom name="steak" type="box" size="0.045 0.03 {h}" mass="0.2" rgba="0.55 0.12 0.1 1" '
           f'friction="1 0.01 0.001" {obj}/>'
           f'<site name="steak_grasp" size="0.005" rgba="0 0 0 0" group="4"/></body>')
  return chicken + steak


@struct.dataclass
class GrillState:
  grill: jax.Array        # (3,) grill base centre
  grill_quat: jax.Array   # (4,)
  meat: jax.Array         # (2, 3) grasp points (meat centres) at reset, in MEATS order
  meat_yaw: jax.Array     # (2,) meat yaws (their long axis), world frame
  area: jax.Array         # (3,) side area centre on the table
  grate_spot: jax.Array   # (3,) where a meat goes on the grate (centre, on the grate's top)


def place_grill(scene, rng, init):
  """Random grill pose; returns (episode, grill centre, grill quaternion, side area centre, side (+-1))."""
  rng_xy, rng_yaw = jax.random.split(rng)
  xy = jax.random.uniform(rng_xy, (2,), minval=jnp.array(SPAWN_LOW), maxval=jnp.array(SPAWN_HIGH))
  yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
  quat = transforms.yaw_quat(yaw)
  grill = jnp.append(xy, TABLE_Z)
  side = jnp.where(xy[1] > 0, -1.0, 1.0)
  area = grill + transforms.quat_rotate(quat, jnp.array([0.0, side * SIDE_OFFSET, 0.0]))
  episode = place_body(init, scene.body_id("grill"), grill, quat)
  episode = place_body(episode, scene.body_id("side_area"), area + jnp.array([0.0, 0.0, 0.0008]), quat)
  return episode, grill, quat, area, side


def yaw_of(quat):
  return 2 * jnp.arctan2(quat[3], quat[0])


class GrillTask(Task):
  """Shared scene, layout helpers and pick-and-place expert of the two grill tasks."""
  variation_count = 2
  max_steps = 6

  def objects(self):
    area = fixtures.marker_xml("side_area", "box", f"{AREA_HALF} {AREA_HALF} 0.0008", "0.85 0.85 0.8 1")
    return SceneObjects(worldbody=grill_xml() + meats_xml() + area,
                        graspables=tuple(Graspable(m, f"{m}_grasp") for m in MEATS))

  def setup(self, scene):
    super().setup(scene)
    self._meat_qpos = [scene.joint_qpos(m) for m in MEATS]
    self._meat_bodies = jnp.array([scene.body_id(m) for m in MEATS])

  def place_meats(self, episode, centres, yaws):
    """Writes the (2, 3) meat centres and (2,) yaws into qpos."""
    qpos = episode.qpos
    for k, adr in enumerate(self._meat_qpos):
      qpos = set_free_pose(qpos, adr, centres[k], transforms.yaw_quat(yaws[k]))
    return episode.replace(qpos=qpos)

  def meat_centre(self, d, meat):
    return d.xpos[self._meat_bodies[meat]]

  def move_plan(self, episode, meat, goal_surface):
    """Pick meat `meat` (traced index) and put it down centred over `goal_surface` (3,), a point on the
    surface it should rest on."""
    s = episode.task
    grasp, yaw = s.meat[meat], s.meat_yaw[meat]
    # At hand yaw 0 the fingers close along world y, across a meat lying along x; the gripper is
    # symmetric, so fold into +-90 degrees.
    finger_yaw = jnp.mod(yaw + jnp.pi / 2, jnp.pi) - jnp.pi / 2
    rest = jnp.asarray([MEAT_REST[m] for m in MEATS])[meat]
    carry_z = s.grill[2] + GRATE_TOP + LIFT
    drop = goal_surface + jnp.array([0.0, 0.0, rest + RELEASE])
    above = lambda p: p.at[2].set(carry_z)
    return pad_plan([action(grasp + jnp.array([0.0, 0.0, 0.06]), 1.0, finger_yaw), action(grasp, 0.0, finger_yaw),
                     action(above(grasp), 0.0, finger_yaw), action(above(drop), 0.0, finger_yaw),
                     action(drop, 1.0, finger_yaw)], self.max_steps)


@register
class MeatOffGrill(GrillTask):
  name = "meat_off_grill"

  def instructions(self, variation):
    m = MEATS[self.check_variation(variation)]
    return (f"take the {m} off the grill", f"pick up the {m} and place it next to the grill",
            f"remove the {m} from the grill and set it down to the side")

  def sample(self, rng, variation, init):
    rng_grill, rng_order, rng_jit, rng_yaw = jax.random.split(rng, 4)
    episode, grill, quat, area, _ = place_grill(self.scene, rng_grill, init)
    order = jnp.where(jax.random.bernoulli(rng_order), 1.0, -1.0)
    jitter = jax.random.uniform(rng_jit, (2, 2), minval=-0.02, maxval=0.02)
    local = jnp.array([[0.0, 0.08], [0.0, -0.08]]) * jnp.array([1.0, order]) + jitter
    heights = jnp.asarray([GRATE_TOP + MEAT_REST[m] for m in MEATS])
    centres = jax.vmap(lambda xy, h: grill + transforms.quat_rotate(quat, jnp.append(xy, h)))(local, heights)
    # Long axes run along the grate's x (away from the robot), so the closing fingers cross them.
    yaws = yaw_of(quat) + jax.random.uniform(rng_yaw, (2,), minval=-0.3, maxval=0.3)
    episode = self.place_meats(episode, centres, yaws)
    spot = grill + transforms.quat_rotate(quat, jnp.array([0.0, 0.0, GRATE_TOP]))
    return episode.replace(task=GrillState(grill=grill, grill_quat=quat, meat=centres, meat_yaw=yaws, area=area,
                                           grate_spot=spot))

  def evaluate(self, d, episode):
    s = episode.task
    offset = self.meat_centre(d, episode.variation) - s.area
    local = transforms.quat_rotate(transforms.quat_conj(s.grill_quat), offset)
    inside = jnp.all(jnp.abs(local[:2]) <= AREA_HALF) & (local[2] < 0.04)
    return inside & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    return self.move_plan(episode, episode.variation, episode.task.area)
