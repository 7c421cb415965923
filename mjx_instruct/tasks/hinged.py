"""Hinged doors and lids (microwave, fridge, box, laptop, toilet seat): MJCF for a panel on a hinge,
and the geometry of a hand that moves with it.

A hinged part is a body on a hinge joint, nested in a static fixture body that the task places per
episode (see `base.py`: fixtures are joint-free, their pose is overridden through body_pos/body_quat).
The part's body frame has its origin on the hinge line and the fixture's orientation, so its geoms are
written in fixture coordinates relative to the hinge. Hinge angles are measured from qpos0 (the pose
written in the MJCF), so a task opens a part at reset by writing its qpos, never by editing qpos0.

Grasping experts weld the gripper to a handle or edge and then carry the hand around the hinge line: at
each angle the hand's pose is its grasp pose rotated about the hinge (`arc_actions`), so the weld only
takes up the sag of each macro step's straight chord. Pushing experts follow the panel's face with a
closed hand through the same angles.
"""

import abc

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import ROBOT_BASE, TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body


def mjcf_values(values) -> str:
  """Numbers as an MJCF attribute value: "x y z"."""
  return " ".join(f"{float(v):.6g}" for v in np.ravel(values))


def box_geom(half, pos, rgba: str, kind: str = "visual", name: str | None = None, mass: float | None = None,
             euler=None) -> str:
  """One box geom, turned by `euler` (rad, MuJoCo's xyz order) if given; `kind` is a collision kind of
  `collision_attrs`. A part's mass sits on its colliding panel."""
  named = f'name="{name}" ' if name else ""
  weight = f'mass="{mass}" ' if mass is not None else 'mass="0" '
  turned = f'euler="{mjcf_values(euler)}" ' if euler is not None else ""
  return (f'<geom {named}type="box" size="{mjcf_values(half)}" pos="{mjcf_values(pos)}" {turned}rgba="{rgba}" {weight}'
          f'{collision_attrs(kind)}/>')


def site_xml(name: str, pos) -> str:
  """An invisible site, e.g. the grasp site of a `Graspable` part."""
  return f'<site name="{name}" pos="{mjcf_values(pos)}" size="0.005" rgba="0 0 0 0" group="4"/>'


def handle_xml(name: str, center, bar_half, standoff, grasp=None, rgba: str = "0.15 0.15 0.15 1") -> str:
  """A graspable bar `{name}_handle` (articulated collision) held off its panel by two drawn posts.

  center (3,): bar centre in the hinge-body frame; bar_half (3,): its half sizes (the long axis is
  the largest); standoff (3,): vector from the panel face to the bar centre (along one axis).
  Adds the site `{name}_handle` at `grasp` (default: the bar centre), the grasp site of a `Graspable`:
  the controller attaches the part when that site is between the closing fingers.
  """
  center, bar_half, standoff = (np.asarray(v, float) for v in (center, bar_half, standoff))
  grasp = center if grasp is None else np.asarray(grasp, float)
  long_axis = int(np.argmax(bar_half))
  along = np.eye(3)[long_axis] * bar_half[long_axis] * 0.8
  post_half = np.where(np.abs(standoff) > 0, np.abs(standoff) / 2, 0.005)
  posts = "".join(box_geom(post_half, center - standoff / 2 + s * along, rgba) for s in (-1, 1))
  return (box_geom(bar_half, center, rgba, "articulated", name=f"{name}_handle", mass=0.05) + posts +
          site_xml(f"{name}_handle", grasp))


def hinged_body_xml(name: str, pivot, axis, range_rad, geoms: str, damping: float = 1.0,
                    extra: str = "", frictionloss: float = 0.0) -> str:
  """Body `name` on hinge joint `name` through `pivot` (fixture frame) about `axis`, holding `geoms`.

  range_rad: (low, high) joint limits; positive angles turn the part about `axis` by the right-hand rule.
  `extra` is appended inside the body (e.g. sites). frictionloss (N m): a stiff hinge that holds the part
  wherever gravity's torque is smaller; its constraint is made hard (solref/solimp), as MuJoCo's soft default
  lets a held part sink about a degree a second.
  """
  low, high = range_rad
  friction = (f'frictionloss="{frictionloss}" solreffriction="0.01 1" solimpfriction="0.99 0.999 0.001" '
              if frictionloss else "")
  return (f'<body name="{name}" pos="{mjcf_values(pivot)}">'
          f'<joint name="{name}" type="hinge" axis="{mjcf_values(axis)}" range="{low:.6g} {high:.6g}" '
          f'damping="{damping}" '
          f'{friction}armature="0.01" solreflimit="0.005 1"/>'
          f'{geoms}{extra}</body>')


@struct.dataclass
class HingeFrame:
  """A hinge line in the world frame."""
  pivot: jax.Array   # (3,) a point on the hinge line
  axis: jax.Array    # (3,) unit axis; positive joint angles turn about it (right-hand rule)


def hinge_frame(fixture_pos, fixture_quat, local_pivot, local_axis) -> HingeFrame:
  """The world hinge line of a part hinged at `local_pivot` about `local_axis` in a fixture at this pose."""
  pivot = fixture_pos + transforms.quat_rotate(fixture_quat, jnp.asarray(local_pivot, jnp.float32))
  axis = transforms.quat_rotate(fixture_quat, jnp.asarray(local_axis, jnp.float32))
  return HingeFrame(pivot=pivot, axis=axis / jnp.linalg.norm(axis))


def swing_point(frame: HingeFrame, point, angle) -> jax.Array:
  """Where `point` (3,), fixed to the part, goes when the part turns by `angle` more."""
  q = transforms.quat_from_axis_angle(frame.axis, angle)
  return frame.pivot + transforms.quat_rotate(q, point - frame.pivot)


def swing_quat(frame: HingeFrame, quat, angle) -> jax.Array:
  """An orientation (4,) fixed to the part, after the part turns by `angle` more."""
  return transforms.quat_mul(transforms.quat_from_axis_angle(frame.axis, angle), quat)


def arc_actions(frame: HingeFrame, pos, quat, angles, open_fraction: float) -> list[jax.Array]:
  """Actions that carry a TCP at pose (pos, quat) around the hinge, one per entry of `angles` (turns from now).

  Each macro step moves the TCP along the straight chord between arc points, so keep the steps small
  enough that the chord's sag (radius x (1 - cos(step / 2))) stays within a centimetre or so.
  """
  return [action(swing_point(frame, pos, a), open_fraction, quat=swing_quat(frame, quat, a)) for a in angles]


def facing_pose(rng, low, high, max_yaw: float, z: float, yaw_offset: float = 0.0):
  """A fixture pose: xy uniform in the box [low, high], turned to face the arm's base (its -x side
  towards the robot), then by `yaw_offset` and a jitter of up to +-max_yaw. Returns (pos (3,), quat (4,), yaw ())."""
  rng_xy, rng_yaw = jax.random.split(rng)
  xy = jax.random.uniform(rng_xy, (2,), minval=jnp.asarray(low, jnp.float32), maxval=jnp.asarray(high, jnp.float32))
  facing = jnp.arctan2(xy[1] - ROBOT_BASE[1], xy[0] - ROBOT_BASE[0])
  yaw = facing + yaw_offset + jax.random.uniform(rng_yaw, (), minval=-max_yaw, maxval=max_yaw)
  return jnp.append(xy, z), transforms.yaw_quat(yaw), yaw


DOWN = np.array([0.0, 0.0, -1.0], np.float32)


def grasp_and_swing(frame: HingeFrame, grasp, closing, arc, pregrasp: float = 0.08) -> list[jax.Array]:
  """Top-down grasp of a handle at `grasp` (3,) with the fingers closing along `closing` (3,), then the hand
  carried round the hinge through the turns `arc` (rad, from the grasp), still closed.

  For a vertical hinge the arc only yaws the hand, the arm's easiest motion; pick `closing` so that the
  yaw runs from joint 7's far end towards its middle (a pitched grasp sends the wrist through its limits).
  """
  quat = fixtures.hand_quat(jnp.asarray(DOWN), closing)
  steps = [action(grasp + jnp.array([0.0, 0.0, pregrasp]), 1.0, quat=quat), action(grasp, 0.0, quat=quat)]
  return steps + arc_actions(frame, grasp, quat, jnp.asarray(arc), 0.0)


def push_around(frame: HingeFrame, touch, quat, start, angles, via=(),
                lead: float = np.radians(5.0)) -> list[jax.Array]:
  """A closed hand that pushes a panel round its hinge.

  touch (3,), quat (4,): the TCP pose touching the panel's face with the panel shut (angle 0);
  start: the panel's angle now; angles: the panel angles to push it through. The hand first visits the
  `via` points (each (3,), given for the shut panel and turned with it to `start`, e.g. a point above the
  panel, or round its free edge), then comes to `touch` turned `lead` radians ahead of the panel's face,
  closing its fingers on the way, and follows the face.
  """
  here = lambda point, angle: action(swing_point(frame, point, angle), 0.0, quat=swing_quat(frame, quat, angle))
  steps = [here(point, start) for point in via] + [here(touch, start + lead)]
  return steps + [here(touch, angle) for angle in angles]


@struct.dataclass
class HingedState:
  fixture_pos: jax.Array     # (3,) the fixture's base centre
  fixture_quat: jax.Array    # (4,) its orientation, x into it (away from the robot)
  hinge: HingeFrame          # the part's hinge line, world frame
  grasp: jax.Array           # (3,) the part's grasp point with the part shut, world frame


class HingedTask(Task):
  """Shared parts of the tasks that open or close one hinged part (door, lid) of a static fixture that
  faces the robot.

  Subclasses set FIXTURE (the fixture's body), PART (the hinged body and its hinge; its grasp site is
  `{PART}_handle`), PIVOT / AXIS (the hinge in the fixture frame; positive angles open the part), GRASP
  (the grasp point, fixture frame, part shut), SPAWN_LOW / SPAWN_HIGH / MAX_YAW (and optionally
  YAW_OFFSET, START_ANGLE, GRASPED), and `fixture_xml()`.
  """
  FIXTURE: str
  PART: str
  PIVOT: np.ndarray
  AXIS: np.ndarray
  GRASP: np.ndarray
  SPAWN_LOW: tuple
  SPAWN_HIGH: tuple
  MAX_YAW: float
  YAW_OFFSET = 0.0    # the fixture turns this far (rad) from facing the robot, +-MAX_YAW
  START_ANGLE = 0.0   # the part's angle at reset (rad)
  GRASPED = True      # pushing tasks attach nothing: no weld, fewer constraints

  @abc.abstractmethod
  def fixture_xml(self) -> str:
    """MJCF of the fixture body FIXTURE holding the hinged body PART."""

  def objects(self):
    graspables = (Graspable(self.PART, f"{self.PART}_handle"),) if self.GRASPED else ()
    return SceneObjects(worldbody=self.fixture_xml(), graspables=graspables)

  def setup(self, scene):
    super().setup(scene)
    self._hinge = scene.joint_qpos(self.PART)

  def sample(self, rng, variation, init):
    pos, quat, _ = facing_pose(rng, self.SPAWN_LOW, self.SPAWN_HIGH, self.MAX_YAW, TABLE_Z, self.YAW_OFFSET)
    grasp = pos + transforms.quat_rotate(quat, jnp.asarray(self.GRASP, jnp.float32))
    episode = place_body(init, self.scene.body_id(self.FIXTURE), pos, quat)
    episode = episode.replace(qpos=episode.qpos.at[self._hinge].set(self.START_ANGLE))
    return episode.replace(task=HingedState(fixture_pos=pos, fixture_quat=quat,
                                            hinge=hinge_frame(pos, quat, self.PIVOT, self.AXIS), grasp=grasp))

  def angle(self, d):
    """The part's hinge angle (rad; 0 = shut)."""
    return d.qpos[self._hinge]

  def to_world(self, episode, local):
    s = episode.task
    return s.fixture_pos + transforms.quat_rotate(s.fixture_quat, jnp.asarray(local, jnp.float32))

  def fixture_dir(self, episode, local):
    return transforms.quat_rotate(episode.task.fixture_quat, jnp.asarray(local, jnp.float32))


class SideDoorTask(HingedTask):
  """A door on a vertical hinge at a front edge (microwave, fridge): its handle is grasped top-down and
  carried round the hinge (opening), or a closed hand pushes the door's outer face round (closing).
  CLOSING is the finger closing direction of the grasp and the push, fixture frame.
  """
  CLOSING: np.ndarray

  def pull_plan(self, episode, arc, pregrasp: float = 0.08):
    """Grasp the handle from above, then carry it round the hinge through the door angles `arc` (rad)."""
    s = episode.task
    steps = grasp_and_swing(s.hinge, s.grasp, self.fixture_dir(episode, self.CLOSING), arc, pregrasp)
    return pad_plan(steps, self.max_steps)

  def push_plan(self, episode, touch, angles, via=(), lead: float = np.radians(5.0)):
    """A closed top-down hand pushes the door from START_ANGLE through the door angles `angles` (rad).

    touch (3,): the TCP touching the shut door's outer face; via: points to pass first (`push_around`);
    all in the fixture frame, for the shut door. The fingers close along CLOSING, so the hand's thin
    side meets the face.
    """
    s = episode.task
    quat = fixtures.hand_quat(jnp.asarray(DOWN), self.fixture_dir(episode, self.CLOSING))
    steps = push_around(s.hinge, self.to_world(episode, touch), quat, self.START_ANGLE, angles,
                        [self.to_world(episode, v) for v in via], lead)
    return pad_plan(steps, self.max_steps)


class PushedShutDoor(SideDoorTask):
  """Closing a side door that starts START_ANGLE open: a closed hand passes the VIA points, meets the door's
  outer face at TOUCH (fixture frame, door shut; see `push_plan`) and sweeps it shut in two macro steps round
  the hinge, grasping nothing. Success: the door is within CLOSED (rad) of shut. Mix in before the fixture's
  SideDoorTask subclass: `class CloseMicrowave(hinged.PushedShutDoor, Microwave)`.
  """
  GRASPED = False
  TOUCH: np.ndarray
  VIA: tuple
  CLOSED: float

  def evaluate(self, d, episode):
    return self.angle(d) < self.CLOSED, episode

  def expert(self, episode):
    return self.push_to(episode, 0.0)

  def push_to(self, episode, final_angle):
    """Come down beside the open door and push it round to `final_angle` (rad) in two macro steps."""
    return self.push_plan(episode, self.TOUCH, [(self.START_ANGLE + final_angle) / 2, final_angle], via=self.VIA)


# The closed top-down hand's collision boxes as (x, z) corners relative to its TCP, with x across the
# fingers' closing direction and z up (sim/robot.py): finger pads, then the palm above them.
_HAND_CORNERS_XZ = np.array([(x, z) for x in (-0.011, 0.011) for z in (-0.009, 0.045)] +
                            [(x, z) for x in (-0.025, 0.025) for z in (0.045, 0.101)])


def hand_clearance(normal_xz) -> float:
  """How far the closed top-down hand reaches from its TCP towards -normal (a unit (x, z) vector)."""
  return float(np.max(-_HAND_CORNERS_XZ @ np.asarray(normal_xz, float)))


def lid_axes(angle):
  """(along, normal): unit vectors (fixture frame) along a lid hinged about +y, from its hinge towards its
  free edge, and its outer face's normal, at `angle` (0 = shut, the free edge towards the robot)."""
  c, s = np.cos(angle), np.sin(angle)
  return np.array([-c, 0.0, s]), np.array([s, 0.0, c])


class LidTask(HingedTask):
  """A lid on a horizontal hinge along the fixture's y at its back (laptop, toilet seat, box): positive
  angles lift the free edge (towards the robot when shut) up and back.

  LID_HALF_THICK: half the lid's thickness (the hinge lies in its mid-plane). Opening grasps the lid's
  side edge from the robot's left, fingers closing across its thickness: turning about the hinge then
  only rolls the hand about its approach axis. Closing presses a closed top-down hand on the lid's outer
  face and follows it down.
  """
  AXIS = np.array([0.0, 1.0, 0.0])
  LID_HALF_THICK: float

  def lift_plan(self, episode, arc, pregrasp: float = 0.08):
    """Side grasp at GRASP (turned with the lid to START_ANGLE), then the lid carried round its hinge
    through the lid angles `arc` (rad)."""
    s = episode.task
    approach = self.fixture_dir(episode, [0.0, -1.0, 0.0])
    quat = fixtures.hand_quat(approach, self.fixture_dir(episode, [0.0, 0.0, 1.0]))
    grasp = swing_point(s.hinge, s.grasp, self.START_ANGLE)
    quat = swing_quat(s.hinge, quat, self.START_ANGLE)
    steps = [action(grasp - pregrasp * approach, 1.0, quat=quat), action(grasp, 0.0, quat=quat)]
    turns = jnp.asarray(arc) - self.START_ANGLE
    return pad_plan(steps + arc_actions(s.hinge, grasp, quat, turns, 0.0), self.max_steps)

  def press_plan(self, episode, radius: float, angles, lead: float = np.radians(5.0), above: float = 0.08,
                 press: float = 0.003):
    """A closed top-down hand comes down `lead` beyond the lid's outer face (at START_ANGLE), `radius`
    from the hinge, then keeps touching the face (sinking `press` into it) while the lid turns through
    `angles` (rad, static)."""
    tcp = []
    for a in [self.START_ANGLE + lead, *angles]:
      along, normal = lid_axes(a)
      reach = self.LID_HALF_THICK + hand_clearance(normal[[0, 2]]) - press
      tcp.append(self.to_world(episode, self.PIVOT + radius * along + reach * normal))
    quat = fixtures.hand_quat(jnp.asarray(DOWN), self.fixture_dir(episode, [0.0, 1.0, 0.0]))
    steps = [action(tcp[0] + jnp.array([0.0, 0.0, above]), 0.0, quat=quat)]
    return pad_plan(steps + [action(p, 0.0, quat=quat) for p in tcp], self.max_steps)
