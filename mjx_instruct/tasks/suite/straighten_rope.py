"""straighten_rope: drag each end of the rope onto its patch, leaving the rope straight (RLBench `straighten_rope`).

A rope of 8 capsule links (1.2 cm thick, 5 cm long: 40 cm in all, 20 g a link) joined by damped
ball joints lies on the table in an S-curve (the links' headings follow 75 degrees x cos along
the rope, mirrored at random), its ends ("head" and "tail") 24.6 cm apart on the line through two
static 5 x 10 cm target patches 39 cm apart, the head 8 cm and the tail 6.4 cm short of its
patch. The layout is placed at a random spot with the patches' line within +-45 degrees of
across the robot (either end to its left), kept so that every hand pose lies in the workspace.
One variation. Success: the head's tip is in the 6 x 10 x 2 cm region on the head's patch and the
tail's tip in the one on the tail's patch.

The expert grasps the tail link top-down across it (the link is welded to the hand), drags it
1.4 cm above the table onto its patch while turning it to lie along the patches' line, lets go
and lifts, then does the same with the head link, which pulls the rope nearly straight.
Differences from RLBench: 8 links of 5 cm (RLBench: 18 cylinder links of 2 cm), so MJX steps a
shallower tree with fewer contacts: the links touch only an invisible plane at the table top
(their own pair bit) and the two end links also the gripper; links never touch each other, so
the rope could pass through itself (the expert's drags never fold it). The held end link is
welded to the hand and keeps the slant it was grasped at, so the expert turns it to lie along
the line as it drags. The layout's yaw is limited as above (RLBench: +-180 degrees) so the low
grasps at both ends stay reachable.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import robot, transforms
from mjx_instruct.sim.collision_groups import CONTYPE, TASK_PAIR
from mjx_instruct.sim.scene import ROBOT_BASE, TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import TOP_DOWN, Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

WORKSPACE_LOW, WORKSPACE_HIGH = (0.0, -0.3), (0.42, 0.3)
MAX_TURN = np.pi / 4                  # the patches' line within +-45 degrees of the world's y axis
LINKS = 8
LINK_LENGTH, LINK_RADIUS, LINK_MASS = 0.05, 0.006, 0.02
BEND = np.radians(75.0)               # amplitude of the links' headings along the S-curve
# Task frame: the patches lie on its x axis, the head's at -PATCH_X; the rope runs from the head's tip (link 0's
# start) to the tail's tip (link 7's end). Link k's heading at reset, before the random mirror:
HEADINGS = BEND * np.cos(2 * np.pi * (np.arange(LINKS) + 0.5) / LINKS)
SPAN = LINK_LENGTH * np.sum(np.cos(HEADINGS))   # between the tips; the curve ends on the x axis
PATCH_X = 0.195
PATCH_HALF = np.array([0.025, 0.05])
REGION_HALF = np.array([0.03, 0.05, 0.01])
HEAD_DRAG = 0.08                      # the head's tip starts this far short of its patch
HEAD_START = -PATCH_X + HEAD_DRAG
GRASP_HEIGHT = 0.012                  # TCP above the table at a grasp: the finger tips clear it by 3 mm
DRAG_HEIGHT = 0.02                    # TCP height in a drag: the held end link's axis rides 1.4 cm up
LIFT = 0.10


@struct.dataclass
class RopeState:
  origin: jax.Array   # (3,) task origin on the table (midway between the patches)
  yaw: jax.Array      # () the patches' line
  mirror: jax.Array   # () +1 or -1: the S-curve's sense


def _task_point(s: RopeState, p):
  return transforms.from_yaw_frame(s.origin, s.yaw, jnp.asarray(p, jnp.float32))


def _headings(s: RopeState):
  return s.mirror * jnp.asarray(HEADINGS, jnp.float32)


def _link_starts(s: RopeState):
  """(LINKS, 2) task-frame start points of the links at reset (the head's tip first)."""
  h = _headings(s)
  steps = LINK_LENGTH * jnp.stack([jnp.cos(h), jnp.sin(h)], axis=-1)
  return jnp.array([HEAD_START, 0.0]) + jnp.cumsum(steps, axis=0) - steps


def _rope_xml() -> str:
  """Nested link bodies rope0 (free) ... rope7 (ball joints); each body's frame sits at its link's start, x along it."""
  def link(k):
    ends = k in (0, LINKS - 1)
    # Every link touches the plane at the table top; the end links also the gripper.
    affinity = TASK_PAIR | (CONTYPE["gripper"] if ends else 0)
    joint = '<freejoint name="rope0"/>' if k == 0 else \
        f'<joint name="rope{k}" type="ball" damping="0.002" armature="0.0001"/>'
    sites = ""
    if k == 0:
      sites = (f'<site name="rope_head" pos="0 0 0" size="0.004" rgba="0 0 0 0" group="4"/>'
               f'<site name="rope_head_grasp" pos="{LINK_LENGTH / 2} 0 0" size="0.004" rgba="0 0 0 0" group="4"/>')
    if k == LINKS - 1:
      sites = (f'<site name="rope_tail" pos="{LINK_LENGTH} 0 0" size="0.004" rgba="0 0 0 0" group="4"/>'
               f'<site name="rope_tail_grasp" pos="{LINK_LENGTH / 2} 0 0" size="0.004" rgba="0 0 0 0" group="4"/>')
    rgba = "0.85 0.75 0.2 1" if ends else "0.75 0.55 0.25 1"
    child = link(k + 1) if k + 1 < LINKS else ""
    pos = f"0 0 {TABLE_Z + LINK_RADIUS}" if k == 0 else f"{LINK_LENGTH} 0 0"
    return (f'<body name="rope{k}" pos="{pos}">{joint}'
            f'<geom name="rope{k}" type="capsule" size="{LINK_RADIUS}" fromto="0 0 0 {LINK_LENGTH} 0 0" '
            f'mass="{LINK_MASS}" rgba="{rgba}" contype="0" conaffinity="{affinity}"/>{sites}{child}</body>')
  return link(0)


@register
class StraightenRope(Task):
  name = "straighten_rope"
  variation_count = 1
  max_steps = 10

  def objects(self):
    # The table top for the rope alone: cheaper plane-capsule contacts, and no pairs with the table box.
    ground = (f'<geom name="rope_ground" type="plane" size="1 1 0.1" pos="0 0 {TABLE_Z}" group="3" rgba="0 0 0 0" '
              f'contype="{TASK_PAIR}" conaffinity="0"/>')
    patch_size = f"{PATCH_HALF[0]} {PATCH_HALF[1]} 0.0005"
    patches = (fixtures.marker_xml("head_patch", "box", patch_size, "0.2 0.6 0.9 1")
               + fixtures.marker_xml("tail_patch", "box", patch_size, "0.9 0.3 0.3 1"))
    return SceneObjects(worldbody=ground + _rope_xml() + patches,
                        graspables=(Graspable("rope0", "rope_head_grasp"),
                                    Graspable(f"rope{LINKS - 1}", "rope_tail_grasp")))

  def setup(self, scene):
    super().setup(scene)
    self._root_qpos = scene.joint_qpos("rope0")
    self._ball_qpos = np.array([scene.joint_qpos(f"rope{k}") for k in range(1, LINKS)])
    self._head, self._tail = scene.site_id("rope_head"), scene.site_id("rope_tail")
    self._patches = scene.body_id("head_patch"), scene.body_id("tail_patch")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("straighten rope",
            "pull the rope straight",
            "grasping each end of the rope in turn, leave the rope straight on the table",
            "pull each end of the rope until is is straight",
            "tighten the rope",
            "pull the rope tight")

  def sample(self, rng, variation, init):
    rng_yaw, rng_flip, rng_mirror, rng_xy = jax.random.split(rng, 4)
    # Either end may lie on the robot's left.
    flip = jnp.pi * jax.random.bernoulli(rng_flip).astype(jnp.float32)
    yaw = jnp.pi / 2 + flip + jax.random.uniform(rng_yaw, (), minval=-MAX_TURN, maxval=MAX_TURN)
    mirror = jnp.where(jax.random.bernoulli(rng_mirror), 1.0, -1.0)
    s = RopeState(origin=jnp.zeros(3), yaw=yaw, mirror=mirror)
    # The origin is drawn so that every link start and both patches' centres lie in the workspace.
    points = jnp.concatenate([_link_starts(s), jnp.array([[-PATCH_X, 0.0], [PATCH_X, 0.0]])])
    points_xy = transforms.quat_rotate(transforms.yaw_quat(yaw)[None],
                                       jnp.concatenate([points, jnp.zeros((len(points), 1))], axis=1))[:, :2]
    low = jnp.asarray(WORKSPACE_LOW) - jnp.min(points_xy, axis=0)
    high = jnp.asarray(WORKSPACE_HIGH) - jnp.max(points_xy, axis=0)
    s = s.replace(origin=jnp.append(jax.random.uniform(rng_xy, (2,), minval=low, maxval=high), TABLE_Z))

    headings = _headings(s)
    root = _task_point(s, jnp.array([HEAD_START, 0.0, LINK_RADIUS]))
    qpos = set_free_pose(init.qpos, self._root_qpos, root, transforms.yaw_quat(yaw + headings[0]))
    for k in range(1, LINKS):  # each ball joint turns its link by the change of heading
      adr = int(self._ball_qpos[k - 1])
      qpos = qpos.at[adr:adr + 4].set(transforms.yaw_quat(headings[k] - headings[k - 1]))
    episode = init.replace(qpos=qpos, task=s)
    quat = transforms.yaw_quat(yaw)
    for patch, x in zip(self._patches, (-PATCH_X, PATCH_X)):
      episode = place_body(episode, patch, _task_point(s, [x, 0.0, 0.0005]), quat)
    return episode

  def evaluate(self, d, episode):
    s = episode.task
    tips = jnp.stack([d.site_xpos[self._head], d.site_xpos[self._tail]])
    centres = jnp.array([[-PATCH_X, 0.0, REGION_HALF[2]], [PATCH_X, 0.0, REGION_HALF[2]]])
    local = transforms.to_yaw_frame(s.origin, s.yaw, tips) - centres
    return jnp.all(jnp.abs(local) <= jnp.asarray(REGION_HALF, jnp.float32)), episode

  def expert(self, episode):
    return pad_plan(straighten_actions(episode.task), self.max_steps)


def _wrist_centred_yaw(yaw, point):
  """`yaw` of a top-down hand at `point`, give or take pi (the gripper is symmetric), chosen mid-range for joint 7.

  A top-down hand's yaw is about q1 - (q7 - HOME_QPOS[6]), with q1 close to the arm's azimuth to the point, so
  the yaw whose offset from azimuth + HOME_QPOS[6] is within +-pi/2 leaves joint 7 (range +-2.9 rad) over 1.3 rad
  of room either way, enough for the drag's turn.
  """
  azimuth = jnp.arctan2(point[1] - ROBOT_BASE[1], point[0] - ROBOT_BASE[0])
  centre = azimuth + robot.HOME_QPOS[6]
  return centre + jnp.mod(yaw - centre + jnp.pi / 2, jnp.pi) - jnp.pi / 2


def _end_moves(s: RopeState, link: int, grasp: float, drag_to: float):
  """Grasp end link `link` across its middle, drag it along the patches' line until its tip is at `drag_to` (task x)
  with the link along the line, let go and lift: five macro steps."""
  heading = _headings(s)[link]
  middle = _link_starts(s)[link] + 0.5 * LINK_LENGTH * jnp.stack([jnp.cos(heading), jnp.sin(heading)])
  # The fingers close across the link (a top-down hand yawed by the link's heading), and the drag turns the hand
  # back by the heading: both poses share the yaw halfway through that turn, folded to suit the wrist.
  halfway_yaw = _wrist_centred_yaw(s.yaw + 0.5 * heading, _task_point(s, jnp.append(middle, 0.0)))
  grasp_quat = transforms.quat_mul(transforms.yaw_quat(halfway_yaw + 0.5 * heading), jnp.asarray(TOP_DOWN))
  drag_quat = transforms.quat_mul(transforms.yaw_quat(halfway_yaw - 0.5 * heading), jnp.asarray(TOP_DOWN))
  # The tail's tip lies half a link past the middle along the line, the head's half a link before it.
  tip_side = 1.0 if link == LINKS - 1 else -1.0
  drag_end = jnp.array([drag_to - tip_side * 0.5 * LINK_LENGTH, 0.0])
  grasp_point = _task_point(s, jnp.append(middle, GRASP_HEIGHT))
  drag_point = _task_point(s, jnp.append(drag_end, DRAG_HEIGHT))
  up = jnp.array([0.0, 0.0, LIFT])
  return [action(grasp_point + up, 1.0, quat=grasp_quat),
          action(grasp_point, grasp, quat=grasp_quat),
          action(drag_point, grasp, quat=drag_quat),
          action(drag_point, 1.0, quat=drag_quat),
          action(drag_point + up, 1.0, quat=drag_quat)]


def straighten_actions(s: RopeState, grasp: float = 0.0, head_drag_to: float = -PATCH_X):
  """The expert's macro steps: the tail, then the head. `grasp` is the gripper command at the grasps,
  `head_drag_to` where the head's tip is left (task x)."""
  return _end_moves(s, LINKS - 1, grasp, PATCH_X) + _end_moves(s, 0, grasp, head_drag_to)
