"""close_jar: put the lid on the jar of the named colour and screw it shut (RLBench `close_jar`).

Two static jars (8 x 8 x 10 cm, 1 cm walls) and a free lid (7 x 7 x 2.1 cm, 1 kg) lying on the
table, all three resampled at least 13 cm apart, the jars with a random yaw. Variations: 20
colours; the target jar is jar (variation mod 2), the other jar takes another colour. Success:
the lid sits in a 5 x 5 x 2 cm region at the target jar's mouth, nothing is grasped, and the lid
has been turned more than 60 degrees about the vertical since it first sat there.

The expert grasps the lid top-down, lifts it, carries it over the target jar, lowers it onto the
rim and, still holding it, twists it 90 degrees clockwise, then lets go.
Differences from RLBench: MJX has no threads, so "screwing" is a twist of the seated lid: the task
latches the lid's yaw when it first sits on the mouth and counts the turn from there (RLBench's
success test ignores the twist). The jar is a square box tube and the lid a square plate (so the
7 cm lid fits the gripper's 8 cm opening); the jar walls touch free objects only, so the gripper
passes through them.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import colors, placement
from mjx_instruct.tasks.base import Task, action, grasp_yaw, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

JAR_HALF, JAR_HEIGHT, WALL = 0.04, 0.10, 0.01
LID_HALF, LID_HALF_Z = 0.035, 0.0105
SPAWN_LOW, SPAWN_HIGH = (0.02, -0.24), (0.36, 0.24)
MIN_SPACING = 0.13
GRASP_HEIGHT = 0.012     # TCP above the table when grasping: fingertips stay clear of it
SEAT_GAP = 0.003         # lid bottom above the rim when lowered, so the held lid does not press into it
CARRY_HEIGHT = 0.17      # TCP above the table while carrying: the lid clears both jars
PLACE_YAW = np.pi / 6    # hand yaw when seating; the clockwise twist ends at -60 degrees, inside the wrist range
TWIST = np.pi / 2
MIN_TURN = np.pi / 3
REGION_HALF, REGION_HALF_Z = 0.025, 0.01
_OBJECTS_ONLY = f'contype="0" conaffinity="{CONTYPE["object"]}"'


def _jar_xml(name: str) -> str:
  h, t, z = JAR_HALF, WALL / 2, JAR_HEIGHT / 2
  walls = "".join(
      f'<geom name="{name}_wall{k}" type="box" size="{sx} {sy} {z}" pos="{x} {y} {z}" rgba="1 1 1 1" {_OBJECTS_ONLY}/>'
      for k, ((sx, sy), (x, y)) in enumerate((((t, h), (h - t, 0)), ((t, h), (-h + t, 0)),
                                              ((h - WALL, t), (0, h - t)), ((h - WALL, t), (0, -h + t)))))
  inside = (f'<geom type="box" size="{h - WALL} {h - WALL} 0.03" pos="0 0 0.03" rgba="0.85 0.5 0.2 1" '
            f'{collision_attrs("visual")}/>')  # jam, drawn only
  return f'<body name="{name}" pos="0.2 0 {TABLE_Z}">{walls}{inside}</body>'


def _lid_xml() -> str:
  return (f'<body name="lid" pos="0 0 {TABLE_Z + LID_HALF_Z}"><freejoint name="lid"/>'
          f'<geom name="lid" type="box" size="{LID_HALF} {LID_HALF} {LID_HALF_Z}" mass="1" rgba="0.6 0.6 0.62 1" '
          f'friction="1 0.01 0.001" {collision_attrs("object")}/>'
          f'<geom type="box" size="0.02 0.02 0.002" pos="0 0 {LID_HALF_Z}" rgba="0.45 0.45 0.48 1" '
          f'{collision_attrs("visual")}/>'
          f'<site name="lid_grasp" size="0.004" rgba="0 0 0 0" group="4"/></body>')


def _yaw_of(quat):
  return 2.0 * jnp.arctan2(quat[3], quat[0])


@struct.dataclass
class JarState:
  jars: jax.Array        # (2, 3) jar origins on the table
  target: jax.Array      # () int32 index of the target jar
  lid: jax.Array         # (3,) lid centre at reset
  lid_yaw: jax.Array     # ()
  seated: jax.Array      # () bool: the lid sat on the target jar's mouth after the last macro step
  seated_yaw: jax.Array  # () the lid's yaw when it came to sit there


@register
class CloseJar(Task):
  name = "close_jar"
  variation_count = 20
  max_steps = 6

  def objects(self):
    return SceneObjects(worldbody=_jar_xml("jar0") + _jar_xml("jar1") + _lid_xml(),
                        graspables=(Graspable("lid", "lid_grasp"),), max_geom_pairs=8)

  def setup(self, scene):
    super().setup(scene)
    self._lid = scene.body_id("lid")
    self._lid_qpos = scene.joint_qpos("lid")
    self._jar_geoms = [jnp.array([scene.geom_id(f"jar{j}_wall{k}") for k in range(4)]) for j in range(2)]

  def instructions(self, variation):
    c = colors.COLOR_NAMES[self.check_variation(variation)]
    return (f"close the {c} jar", f"screw on the {c} jar lid",
            f"grasping the lid, lift it from the table and use it to seal the {c} jar",
            f"pick up the lid from the table and put it on the {c} jar")

  def sample(self, rng, variation, init):
    rng_xy, rng_yaw, rng_lid_yaw, rng_col = jax.random.split(rng, 4)
    xy = placement.sample_separated(rng_xy, 3, SPAWN_LOW, SPAWN_HIGH, MIN_SPACING)
    jar_yaw = jax.random.uniform(rng_yaw, (2,), minval=-jnp.pi, maxval=jnp.pi)
    lid_yaw = jax.random.uniform(rng_lid_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
    jars = jnp.concatenate([xy[:2], jnp.full((2, 1), TABLE_Z)], axis=1)
    episode = init
    for j in range(2):
      episode = place_body(episode, self.scene.body_id(f"jar{j}"), jars[j], transforms.yaw_quat(jar_yaw[j]))
    target = variation % 2
    other = placement.sample_distinct(rng_col, 1, len(colors.COLOR_NAMES), variation)[0]
    rgb = jnp.asarray(colors.COLOR_RGB)
    rgba = episode.geom_rgba
    for j in range(2):
      rgba = rgba.at[self._jar_geoms[j], :3].set(jnp.where(j == target, rgb[variation], rgb[other]))
    lid = jnp.append(xy[2], TABLE_Z + LID_HALF_Z)
    qpos = set_free_pose(episode.qpos, self._lid_qpos, lid, transforms.yaw_quat(lid_yaw))
    return episode.replace(qpos=qpos, geom_rgba=rgba, task=JarState(
        jars=jars, target=target.astype(jnp.int32), lid=lid, lid_yaw=lid_yaw, seated=jnp.bool_(False),
        seated_yaw=jnp.float32(0.0)))

  def evaluate(self, d, episode):
    s = episode.task
    offset = d.xpos[self._lid] - s.jars[s.target]
    seated = (jnp.all(jnp.abs(offset[:2]) <= REGION_HALF)
              & (jnp.abs(offset[2] - JAR_HEIGHT - LID_HALF_Z) <= REGION_HALF_Z))
    yaw = _yaw_of(d.xquat[self._lid])
    turn = jnp.abs(jnp.arctan2(jnp.sin(yaw - s.seated_yaw), jnp.cos(yaw - s.seated_yaw)))
    screwed = seated & s.seated & (turn > MIN_TURN)
    free = self.attached_body(d) < 0
    # The yaw latches when the lid comes to sit on the mouth; lifting it off forgets it.
    seated_yaw = jnp.where(seated & ~s.seated, yaw, s.seated_yaw)
    return screwed & free, episode.replace(task=s.replace(seated=seated, seated_yaw=seated_yaw))

  def expert(self, episode):
    s = episode.task
    yaw = grasp_yaw(s.lid_yaw)
    grasp = s.lid.at[2].set(TABLE_Z + GRASP_HEIGHT)
    jar = s.jars[s.target]
    seat = jar.at[2].set(TABLE_Z + JAR_HEIGHT + SEAT_GAP + GRASP_HEIGHT)
    carry = CARRY_HEIGHT + TABLE_Z
    return pad_plan([
        action(grasp + jnp.array([0.0, 0.0, 0.05]), 1.0, yaw), action(grasp, 0.0, yaw),
        action(grasp.at[2].set(carry), 0.0, yaw), action(seat.at[2].set(carry), 0.0, PLACE_YAW),
        action(seat, 0.0, PLACE_YAW), action(seat, 1.0, PLACE_YAW - TWIST)], self.max_steps)
