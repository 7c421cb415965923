"""place_cups: hang 1, 2 or 3 mugs by their handles on the spokes of a mug tree (RLBench `place_cups`).

A static mug tree (base disc 15 cm across, post 3.2 cm thick and 30 cm tall, four spokes 1.3 cm
thick and 9.5 cm long, angled up 20 degrees: two opposite ones at h 0.15, two at h 0.21) with one
mug already hanging on spoke 3, placed at a random spot behind the mugs with a yaw of +-90
degrees; three free mugs (6.6 cm across, 8.3 cm tall, handle 3.8 cm deep, 0.75 kg) resampled at
least 14 cm apart with random yaw. Variations: 1, 2 or 3 mugs to hang. Success: at least that
many mugs hang on the free spokes, each with its handle ring around a spoke (the spoke's axis
passes through the ring's hole), and nothing is grasped.

A mug is an octagonal ring of eight wall boxes on a floor box (as pick_up_cup's cups, untapered)
with a handle ring of four capsules (inner and outer bar, top and bottom stub) around a hole of
2.4 x 4.2 cm. The walls touch only the gripper, the floor the table, the gripper and other
floors, and the handle only the spokes and the post, so the gripper passes through the tree and
mugs never touch each other. The expert takes each mug by a wall away from its handle (the wall
that keeps the wrist's yaw small), lifts it over the tree while turning it so that its handle
faces the spoke and the hole's axis runs along it, lowers the hole onto the spoke's axis 3 cm beyond its
tip, slides it along the spoke to 5.5 cm from the post's axis, 4 mm above resting, lets go (the
mug drops onto the spoke and swings to hang tilted) and backs off upwards. It takes the mugs
nearest the tree's post first (they look alike: index order would be invisible) and fills the two
low spokes, then the high one, so the hand never reaches over a hanging mug.
Differences from RLBench: the success test counts hanging mugs rather than asking mug k to hang
on spoke k (the mugs look alike, so no instruction can say which is which); RLBench's test is
a 7 mm thin region along each spoke. The occupied spoke 3 and its mug are visual only. The mugs
stand farther apart (RLBench: 10 cm) so the open fingers never touch a neighbour. A mug's free
joint is damped and its handle grips the tree harder and more stiffly than MuJoCo's default
contact, so a hanging mug stops swinging within seconds and stays where it was hung (with soft
default contacts it creeps down the spoke to the post). The scene keeps only the nearest 24 pairs
of each geom-type pair per substep.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, TASK_PAIR, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import placement
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.hinged import mjcf_values
from mjx_instruct.tasks.registry import register

MUGS = ("mug0", "mug1", "mug2")
MUG_SPAWN_LOW, MUG_SPAWN_HIGH = (0.0, -0.25), (0.10, 0.25)
MUG_SPACING = 0.14
TREE_LOW, TREE_HIGH = (0.25, -0.06), (0.29, 0.06)
MAX_TREE_YAW = np.pi / 2

MUG_RADIUS = 0.033        # outer apothem of the octagon
MUG_HEIGHT = 0.083
MUG_MASS = 0.75
# Free-joint damping (N s/m, N m s/rad): negligible for a falling mug, but it settles a hanging
# one's swing within seconds, as the friction in a real handle does; undamped, a mug swings on
# and walks down the spoke.
MUG_DAMPING = 0.03
WALL_HALF_THICKNESS = 0.004
FLOOR_HALF, FLOOR_HALF_THICKNESS = 0.022, 0.004
MUG_WALLS = 8
GRIP_BELOW_RIM = 0.025    # TCP height below the rim when gripping a wall
# The handle ring lies in the mug's xz plane (handle along +x), so its hole's axis is the mug's y
# axis. Bar centre lines: x from the inner to the outer bar, z from the bottom to the top stub.
HANDLE_RADIUS = 0.004
HANDLE_INNER_X, HANDLE_OUTER_X = MUG_RADIUS + 0.002, MUG_RADIUS + 0.034
HANDLE_TOP_Z, HANDLE_BOTTOM_Z = MUG_HEIGHT - 0.012, MUG_HEIGHT - 0.062
HANDLE_MASS_SHARE, WALL_MASS_SHARE = 0.1, 0.3   # the rest is the floor's: a low centre of mass

TREE_BASE_RADIUS, TREE_BASE_HEIGHT = 0.075, 0.02
POST_RADIUS, POST_HEIGHT = 0.016, 0.30
SPOKE_RADIUS, SPOKE_LENGTH = 0.0065, 0.095
SPOKE_TILT = np.radians(20.0)
# (height of the spoke's root on the post's axis, yaw in the tree frame) per spoke; spoke 3 holds
# the mug that is already hanging.
SPOKES = ((0.15, 0.0), (0.15, np.pi), (0.21, np.pi / 2), (0.21, -np.pi / 2))
FREE_SPOKES = 3
HANG_AT = 0.055           # along the spoke from the post's axis, where the expert leaves the hole
PRE_SLIDE_AT = SPOKE_LENGTH + 0.03
HANG_GAP = 0.004          # between the spoke and the top stub when the mug is let go
# Where the spoke's axis crosses the handle's hole when the mug is let go, in the mug frame:
# mid-way between the bars, just under the top stub.
HANG_POINT = np.array([(HANDLE_INNER_X + HANDLE_OUTER_X) / 2, 0.0,
                       HANDLE_TOP_Z - HANDLE_RADIUS - HANG_GAP - SPOKE_RADIUS])
CARRY_HEIGHT = 0.36       # TCP above the table while carrying: the handle passes 2 cm over the post
RETREAT = 0.08
STEPS_PER_MUG = 7
# The mug already on spoke 3 hangs tilted about the spoke as far as a free mug comes to rest.
STATIC_MUG_TILT = np.radians(51.0)
# Tree geoms touch only the handles, and the handles only them.
# Handle-on-tree contacts are stiffer and grippier than the defaults: with MuJoCo's default soft
# contacts a hanging mug creeps down the 20-degree spoke at 3 mm/s (with these, about 0.25 mm/s),
# where real friction holds it.
_HANGING_CONTACT = 'friction="1.2 0.01 0.001" solimp="0.99 0.999 0.001" solref="0.01 1"'
_TREE = f'contype="{TASK_PAIR}" conaffinity="0" {_HANGING_CONTACT}'
_HANDLE = f'contype="0" conaffinity="{TASK_PAIR}" {_HANGING_CONTACT}'


def _yaw_quat(yaw: float) -> np.ndarray:
  return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _quat_mul(a, b) -> np.ndarray:
  return np.asarray(transforms.quat_mul(jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32)), np.float64)


def _rotate(q, v) -> np.ndarray:
  return np.asarray(transforms.quat_rotate(jnp.asarray(q, jnp.float32), jnp.asarray(v, jnp.float32)), np.float64)


def spoke_direction(yaw) -> jax.Array:
  """Unit vector along a spoke of this yaw (tree frame), pointing up and away from the post."""
  return jnp.array([jnp.cos(SPOKE_TILT) * jnp.cos(yaw), jnp.cos(SPOKE_TILT) * jnp.sin(yaw), jnp.sin(SPOKE_TILT)])


def wall_grasp(alpha) -> jax.Array:
  """TCP position (mug frame) for a grasp on the wall whose outward normal has yaw `alpha`."""
  r = MUG_RADIUS - WALL_HALF_THICKNESS
  return jnp.stack([r * jnp.cos(alpha), r * jnp.sin(alpha), jnp.float32(MUG_HEIGHT - GRIP_BELOW_RIM)])


def mug_geoms(name: str, colliding: bool) -> str:
  """A mug's geoms in its body frame (origin on the axis at the base, handle along +x).

  Named `{name}_floor`, `{name}_wall{k}` and `{name}_handle{k}`; with `colliding` False all are visual.
  """
  visual = collision_attrs("visual")
  floor_attrs = collision_attrs("object") if colliding else visual
  wall_attrs = f'contype="0" conaffinity="{CONTYPE["gripper"]}"' if colliding else visual
  handle_attrs = _HANDLE if colliding else visual
  r_mid = MUG_RADIUS - WALL_HALF_THICKNESS
  half_width = MUG_RADIUS * np.tan(np.pi / MUG_WALLS)
  walls = "".join(
      f'<geom name="{name}_wall{k}" type="box" size="{WALL_HALF_THICKNESS} {half_width:.5f} {MUG_HEIGHT / 2}" '
      f'pos="{mjcf_values([r_mid * np.cos(phi), r_mid * np.sin(phi), MUG_HEIGHT / 2])}" quat="{mjcf_values(_yaw_quat(phi))}" '
      f'mass="{MUG_MASS * WALL_MASS_SHARE / MUG_WALLS:.5f}" rgba="1 1 1 1" friction="1 0.01 0.001" {wall_attrs}/>'
      for k, phi in enumerate(2 * np.pi * np.arange(MUG_WALLS) / MUG_WALLS))
  xi, xo, zt, zb = HANDLE_INNER_X, HANDLE_OUTER_X, HANDLE_TOP_Z, HANDLE_BOTTOM_Z
  bars = ((xi, zt, xo, zt), (xo, zt, xo, zb), (xo, zb, xi, zb), (xi, zb, xi, zt))
  handle = "".join(
      f'<geom name="{name}_handle{k}" type="capsule" size="{HANDLE_RADIUS}" fromto="{mjcf_values([x0, 0, z0, x1, 0, z1])}" '
      f'mass="{MUG_MASS * HANDLE_MASS_SHARE / len(bars):.5f}" rgba="1 1 1 1" {handle_attrs}/>'
      for k, (x0, z0, x1, z1) in enumerate(bars))
  floor = (f'<geom name="{name}_floor" type="box" size="{FLOOR_HALF} {FLOOR_HALF} {FLOOR_HALF_THICKNESS}" '
           f'pos="0 0 {FLOOR_HALF_THICKNESS}" rgba="1 1 1 1" '
           f'mass="{MUG_MASS * (1 - WALL_MASS_SHARE - HANDLE_MASS_SHARE):.4f}" {floor_attrs}/>')
  return floor + walls + handle


def _mug_xml(name: str) -> str:
  # The grasp site lies on the axis 1.5 cm below the rim: inside the grasp region for a grasp on any wall.
  return (f'<body name="{name}" pos="0 0 {TABLE_Z}"><joint name="{name}" type="free" damping="{MUG_DAMPING}"/>'
          f'{mug_geoms(name, True)}'
          f'<site name="{name}_grasp" pos="0 0 {MUG_HEIGHT - 0.015}" size="0.005" rgba="0 0 0 0" group="4"/>'
          f'</body>')


def _static_mug_pose():
  """(pos, quat) in the tree frame of the mug that hangs on spoke 3 at HANG_AT, tilted about the spoke."""
  height, yaw = SPOKES[3]
  root = np.array([0.0, 0.0, height])
  on_spoke = root + HANG_AT * np.asarray(spoke_direction(yaw), np.float64)
  # Upright, the handle points at the spoke from the mug's side and the hole's axis runs along the
  # spoke; then the mug turns about the spoke's horizontal direction so its body swings under it.
  upright = _yaw_quat(yaw - np.pi / 2)
  tilt_axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])
  tilt = np.concatenate([[np.cos(STATIC_MUG_TILT / 2)], -np.sin(STATIC_MUG_TILT / 2) * tilt_axis])
  quat = _quat_mul(tilt, upright)
  return on_spoke - _rotate(quat, HANG_POINT + np.array([0.0, 0.0, HANG_GAP])), quat


def _tree_xml() -> str:
  visual = collision_attrs("visual")
  wood = 'rgba="0.55 0.38 0.22 1"'
  spokes = ""
  for k, (height, yaw) in enumerate(SPOKES):
    tip = np.array([0.0, 0.0, height]) + SPOKE_LENGTH * np.asarray(spoke_direction(yaw), np.float64)
    spokes += (f'<geom name="spoke{k}" type="capsule" size="{SPOKE_RADIUS}" fromto="0 0 {height} {mjcf_values(tip)}" '
               f'{wood} {_TREE if k < FREE_SPOKES else visual}/>')
  pos, quat = _static_mug_pose()
  return (f'<body name="mug_tree" pos="0.3 0 {TABLE_Z}">'
          f'<geom type="cylinder" size="{TREE_BASE_RADIUS} {TREE_BASE_HEIGHT / 2}" pos="0 0 {TREE_BASE_HEIGHT / 2}" '
          f'{wood} {visual}/>'
          f'<geom name="post" type="capsule" size="{POST_RADIUS}" fromto="0 0 0 0 0 {POST_HEIGHT - POST_RADIUS}" '
          f'{wood} {_TREE}/>'
          f'{spokes}'
          f'<body name="hanging_mug" pos="{mjcf_values(pos)}" quat="{mjcf_values(quat)}">{mug_geoms("hanging_mug", False)}</body>'
          f'</body>')


@struct.dataclass
class CupsState:
  mugs: jax.Array       # (3, 3) mug base centres at reset
  mug_yaw: jax.Array    # (3,)
  spoke_root: jax.Array  # (3, 3) free spokes' roots on the post's axis, world frame
  spoke_dir: jax.Array   # (3, 3) unit vectors along the free spokes, world frame


@register
class PlaceCups(Task):
  name = "place_cups"
  variation_count = 3
  max_steps = STEPS_PER_MUG * len(MUGS) - 1

  def objects(self):
    return SceneObjects(worldbody=_tree_xml() + "".join(_mug_xml(m) for m in MUGS),
                        graspables=tuple(Graspable(m, f"{m}_grasp") for m in MUGS),
                        # The pairs that matter: each ring on its spoke (4 capsule pairs a mug), the
                        # held mug's walls on the pads, the floors on the table.
                        max_geom_pairs=24)

  def setup(self, scene):
    super().setup(scene)
    self._qpos = [scene.joint_qpos(m) for m in MUGS]
    self._mugs = jnp.array([scene.body_id(m) for m in MUGS])
    self._tree = scene.body_id("mug_tree")

  def instructions(self, variation):
    n = self.check_variation(variation) + 1
    if n == 1:
      return ("place 1 cup on the cup holder", "pick up one cup and put it on the mug tree",
              "move 1 mug from the table to the cup holder",
              "pick up one cup and slide its handle onto a spoke on the mug holder")
    return (f"place {n} cups on the cup holder", f"pick up {n} cups and place them on the holder",
            f"move {n} cups from the table to the mug tree",
            f"pick up {n} mugs and slide their handles onto the cup holder spokes")

  def sample(self, rng, variation, init):
    rng_tree, rng_tree_yaw, rng_xy, rng_yaw = jax.random.split(rng, 4)
    tree = jnp.append(jax.random.uniform(rng_tree, (2,), minval=jnp.array(TREE_LOW), maxval=jnp.array(TREE_HIGH)),
                      TABLE_Z)
    tree_yaw = jax.random.uniform(rng_tree_yaw, (), minval=-MAX_TREE_YAW, maxval=MAX_TREE_YAW)
    tree_quat = transforms.yaw_quat(tree_yaw)
    xy = placement.sample_separated(rng_xy, len(MUGS), MUG_SPAWN_LOW, MUG_SPAWN_HIGH, MUG_SPACING)
    mugs = jnp.concatenate([xy, jnp.full((len(MUGS), 1), TABLE_Z)], axis=1)
    mug_yaw = jax.random.uniform(rng_yaw, (len(MUGS),), minval=-jnp.pi, maxval=jnp.pi)
    qpos = init.qpos
    for k, adr in enumerate(self._qpos):
      qpos = set_free_pose(qpos, adr, mugs[k], transforms.yaw_quat(mug_yaw[k]))
    roots = jnp.stack([tree + transforms.quat_rotate(tree_quat, jnp.array([0.0, 0.0, h])) for h, _ in SPOKES[:3]])
    dirs = jnp.stack([transforms.quat_rotate(tree_quat, spoke_direction(yaw)) for _, yaw in SPOKES[:3]])
    episode = place_body(init.replace(qpos=qpos), self._tree, tree, tree_quat)
    return episode.replace(task=CupsState(mugs=mugs, mug_yaw=mug_yaw, spoke_root=roots, spoke_dir=dirs))

  def hanging(self, d, episode) -> jax.Array:
    """(3,) bool: each mug's handle ring is around one of the free spokes."""
    s = episode.task
    pos, quat = d.xpos[self._mugs], d.xquat[self._mugs]
    conj = transforms.quat_conj(quat)[:, None]
    # Each spoke's axis in each mug's frame (mugs x spokes), crossed with the ring's plane y = 0.
    root = transforms.quat_rotate(conj, s.spoke_root[None] - pos[:, None])
    direction = transforms.quat_rotate(conj, jnp.broadcast_to(s.spoke_dir[None], root.shape))
    crosses = jnp.abs(direction[..., 1]) > 0.1
    t = -root[..., 1] / jnp.where(crosses, direction[..., 1], 1.0)
    point = root + t[..., None] * direction
    inside = ((point[..., 0] > HANDLE_INNER_X) & (point[..., 0] < HANDLE_OUTER_X)
              & (point[..., 2] > HANDLE_BOTTOM_Z) & (point[..., 2] < HANDLE_TOP_Z))
    return jnp.any(crosses & (t > 0) & (t < SPOKE_LENGTH) & inside, axis=1)

  def evaluate(self, d, episode):
    needed = episode.variation + 1
    hung = jnp.sum(self.hanging(d, episode))
    return (hung >= needed) & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    s = episode.task
    order = placement.nearest_first(s.mugs, s.spoke_root[0])  # the mugs look alike; the roots lie on the post's axis
    steps = []
    for spoke, mug in enumerate(order):
      steps += hang_mug(s.mugs[mug], s.mug_yaw[mug], s.spoke_root[spoke], s.spoke_dir[spoke])
    plan = pad_plan(steps[:-1], self.max_steps)
    # Stop after the last mug that this variation asks for is let go.
    last = STEPS_PER_MUG * (episode.variation + 1) - 2
    return jnp.where(jnp.arange(self.max_steps)[:, None] > last, plan[last], plan)


def fold(angle):
  """Angle folded into [-pi/2, pi/2): the parallel gripper looks the same turned by pi."""
  return jnp.mod(angle + jnp.pi / 2, jnp.pi) - jnp.pi / 2


def hang_mug(mug, mug_yaw, spoke_root, spoke_dir):
  """The STEPS_PER_MUG actions that take the mug standing at `mug` and hang it on the spoke."""
  heading = jnp.arctan2(spoke_dir[1], spoke_dir[0])
  # The handle points at the spoke from one side of it; take the side that turns the mug least.
  turns = jnp.mod(jnp.stack([heading + jnp.pi / 2, heading - jnp.pi / 2]) - mug_yaw + jnp.pi, 2 * jnp.pi) - jnp.pi
  side = jnp.argmin(jnp.abs(turns))
  turn = turns[side]
  final_yaw = mug_yaw + turn
  # Grasp a wall away from the handle: the side wall that faces the spoke's tip (the mug's +y
  # wall on side 1, its -y wall on side 0), or one of the three at the back. The hand closes
  # along the wall's normal, so its yaw is the mug's plus alpha + pi/2; of the four walls (45
  # degrees apart) the one is taken that keeps the wrist's yaw smallest at the grasp and at the spoke.
  alphas = jnp.stack([jnp.where(side == 1, jnp.pi / 2, -jnp.pi / 2), jnp.float32(0.75 * jnp.pi),
                      jnp.float32(jnp.pi), jnp.float32(1.25 * jnp.pi)])
  middle = fold(mug_yaw + alphas + jnp.pi / 2 + turn / 2)
  wall = jnp.argmin(jnp.abs(middle))
  alpha = alphas[wall]
  grasp_yaw, place_yaw = middle[wall] - turn / 2, middle[wall] + turn / 2
  grasp = transforms.from_yaw_frame(mug, mug_yaw, wall_grasp(alpha))
  # The mug upright at `final_yaw` with its hang point on the spoke's axis `along` from the root.
  hold = transforms.quat_rotate(transforms.yaw_quat(final_yaw), wall_grasp(alpha) - jnp.asarray(HANG_POINT))
  tcp_at = lambda along: spoke_root + along * spoke_dir + hold
  pre_slide, hung = tcp_at(PRE_SLIDE_AT), tcp_at(HANG_AT)
  up = lambda p, z: p.at[2].set(TABLE_Z + z)
  return [action(grasp + jnp.array([0.0, 0.0, 0.08]), 1.0, grasp_yaw), action(grasp, 0.0, grasp_yaw),
          action(up(grasp, CARRY_HEIGHT), 0.0, grasp_yaw), action(up(pre_slide, CARRY_HEIGHT), 0.0, place_yaw),
          action(pre_slide, 0.0, place_yaw), action(hung, 1.0, place_yaw),
          action(hung + jnp.array([0.0, 0.0, RETREAT]), 1.0, place_yaw)]
