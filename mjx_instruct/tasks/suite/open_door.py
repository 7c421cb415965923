"""open_door: turn the door's lever handle and push the door open (RLBench `open_door`).

A static door frame (two jambs and a head, drawn only) stands on the table facing the robot, at a
random spot 0.38-0.44 m out with a yaw of +-15 degrees (RLBench: +-45). Its door (30 x 1.5 x 46 cm,
1.1 kg; RLBench's is 39 x 1.5 x 91 cm, scaled down so that the handle is in the arm's reach) hangs
on a vertical hinge at the frame's right edge (as the robot sees it) and opens away from the robot,
range 0-70 degrees (RLBench: 0-30). A lever handle (a 10 cm bar, 1.6 x 1.6 cm section, 5.5 cm off
the door's face, its spindle 20 cm above the table and 4.5 cm from the door's free edge; 0.1 kg)
turns on its own hinge about the door's normal, 0-30 degrees as in RLBench, its free end pointing
towards the door's hinge; a weak spring holds it up.

The lock is mechanical (RLBench switches its door hinge's lock from the handle's angle): the lever
carries a latch bolt that pokes 1.6 cm past the door's free edge into a keeper in the jamb, behind
the door, so the shut door swings no more than about 1.5 degrees away. Pressing the lever down
lifts the bolt (it turns with the lever, about the spindle), and past 22 degrees it clears the
keeper's top (RLBench: past 25). A lip on the keeper traps a bolt that is pushed against it, as a loaded latch
binds: the lever must be down before the door is pushed. (Without the lip, a hand that grasps the
lever and swings the door round twists the lever up to 27 degrees and sometimes unlocks it.) Bolt
and keeper collide only with each other.

Variations: 1. The expert (RLBench's waypoints) waits 9 cm in front of the lever's bar, pointing at
the door and tilted 45 degrees down (a level approach is out of the arm's reach this low), comes in
with open fingers straddling the bar and closes them (which attaches the lever, a weld), rolls the
hand 30 degrees about the spindle, pressing the lever down to its stop, and carries it round the
door's hinge in two macro steps to 40 degrees (RLBench: a 4-point arc). Success: the door has turned
more than 25 degrees (RLBench's test).
"""

import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import ARTICULATED, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import fixtures, hinged
from mjx_instruct.tasks.base import action, pad_plan
from mjx_instruct.tasks.registry import register

# Fixture frame: origin on the table at the shut door's centre line, x through the doorway (away from the
# robot), y to the robot's left.
DOOR_HALF = np.array([0.0075, 0.15, 0.23])     # thickness (x), width (y), height (z)
DOOR_BOTTOM = 0.01
DOOR_MASS = 1.1
DOOR_PIVOT = np.array([0.0, -DOOR_HALF[1], 0.0])  # the right edge, mid-thickness, at the table
DOOR_AXIS = np.array([0.0, 0.0, -1.0])        # positive angles swing the free edge away from the robot
DOOR_RANGE = np.radians(70.0)
FRAME_GAP = 0.004                             # between the door's edges and the frame
JAMB_HALF = np.array([0.03, 0.02])            # depth (x) and width (y) of each jamb

LEVER_HEIGHT = 0.2                # spindle above the table
LEVER_INSET = 0.045               # spindle from the door's free edge
LEVER_STANDOFF = 0.055            # bar centre in front of the door's face
LEVER_LENGTH = 0.1                # from the spindle towards the door's hinge
LEVER_HALF_SECTION = 0.008
LEVER_GRASP = 0.06                # the grasp point along the bar, from the spindle
LEVER_RANGE = np.radians(30.0)
LEVER_AXIS = np.array([1.0, 0.0, 0.0])       # positive turns press the bar's free end down
# The lever's body origin: on the spindle, at the door's face (door body frame: origin on the hinge line).
LEVER_ORIGIN = np.array([-DOOR_HALF[0], 2 * DOOR_HALF[1] - LEVER_INSET, LEVER_HEIGHT])

BOLT_HALF = np.array([0.005, 0.018, 0.006])  # thickness (x, inside the door), length (y), height (z)
BOLT_PROTRUSION = 0.016                      # past the door's free edge
UNLOCK = np.radians(22.0)                    # lever angle at which the bolt clears the keeper
KEEPER_FROM_EDGE = 0.002                     # the keeper's near face, past the door's free edge (y)
KEEPER_DEPTH = 0.02                          # along x
BOLT_PLAY = 0.008                            # from the shut door's bolt to the keeper's back wall (x)
# A lip hangs from the keeper's top in front of its wall. A bolt pushed against the wall sits under the lip
# and cannot rise (a loaded latch binds): the lever must be down before the door is pushed. In front of the
# lip, the shut door's bolt rises freely.
LIP_DEPTH = 0.004
LIP_GAP = 0.0015                             # above the bolt's top, lever up


def keeper_top(unlock: float) -> float:
  """The keeper's top above the spindle such that the bolt's lower edge clears it at lever angle `unlock`.

  The bolt turns with the lever about the spindle; over the keeper (more than KEEPER_FROM_EDGE + LEVER_INSET
  out from the spindle) its lowest point is where its lower edge crosses the keeper's near face.
  """
  near = LEVER_INSET + KEEPER_FROM_EDGE
  return (near - BOLT_HALF[2] * np.sin(unlock)) * np.tan(unlock) - BOLT_HALF[2] * np.cos(unlock)


# A collision bit of their own, beyond sim/collision_groups' four kinds: the bolt and the keeper's two boxes touch
# only each other, which costs MJX two contact pairs. The contact is frictionless, so a push on the door cannot
# drag the bolt up the keeper, and as stiff as the grasp welds, so the arm's push sinks it a millimetre at most.
LATCH = 2 * ARTICULATED
LATCH_CONTACT = 'condim="1" solref="0.004 1" solimp="0.95 0.99 0.001"'
BOLT_COLLISION = f'contype="{LATCH}" conaffinity="0" {LATCH_CONTACT}'
KEEPER_COLLISION = f'contype="0" conaffinity="{LATCH}" {LATCH_CONTACT}'

# The grasp point with the door shut, and the lever's spindle, fixture frame.
LEVER_PIVOT = DOOR_PIVOT + LEVER_ORIGIN
GRASP = LEVER_PIVOT + np.array([-LEVER_STANDOFF, -LEVER_GRASP, 0.0])

OPENED = np.radians(25.0)
ARC = np.radians([20.0, 40.0])
APPROACH_PITCH = np.pi / 4        # the hand points at the door, tilted this far below level
PREGRASP = 0.09                   # RLBench's first waypoint: 9 cm in front of the handle


def latch_box(name: str, half, pos, collision: str) -> str:
  """A massless box of the latch (bolt or keeper) with explicit collision attributes."""
  return (f'<geom name="{name}" type="box" size="{hinged.mjcf_values(half)}" pos="{hinged.mjcf_values(pos)}" '
          f'rgba="0.6 0.61 0.64 1" mass="0" '
          f'{collision}/>')


def lever_xml() -> str:
  """The lever handle (body and hinge `door_lever`, bar geom and grasp site `door_lever_handle`) with its bolt,
  in the door body's frame."""
  metal = "0.72 0.73 0.76 1"
  bar_center = np.array([-LEVER_STANDOFF, -(LEVER_LENGTH - LEVER_HALF_SECTION) / 2, 0.0])
  bar_half = np.array([LEVER_HALF_SECTION, (LEVER_LENGTH + LEVER_HALF_SECTION) / 2, LEVER_HALF_SECTION])
  bolt_center = np.array([DOOR_HALF[0], LEVER_INSET + BOLT_PROTRUSION - BOLT_HALF[1], 0.0])
  geoms = (
      hinged.box_geom(bar_half, bar_center, metal, "articulated", name="door_lever_handle")
      + hinged.box_geom((LEVER_STANDOFF / 2, 0.006, 0.006), (-LEVER_STANDOFF / 2, 0, 0), metal)   # spindle
      + latch_box("door_bolt", BOLT_HALF, bolt_center, BOLT_COLLISION)
      + hinged.site_xml("door_lever_handle", (-LEVER_STANDOFF, -LEVER_GRASP, 0.0)))
  # The lever's mass sits on its spindle (gravity would press an unbalanced lever down by itself), and a
  # weak spring holds it up, as a real lever's return spring does.
  return (f'<body name="door_lever" pos="{hinged.mjcf_values(LEVER_ORIGIN)}">'
          f'<joint name="door_lever" type="hinge" axis="{hinged.mjcf_values(LEVER_AXIS)}" range="0 {LEVER_RANGE:.6g}" '
          f'stiffness="2" damping="0.3" armature="0.002" solreflimit="0.005 1"/>'
          f'<inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>{geoms}</body>')


def door_xml(locked: bool = True) -> str:
  """The frame (body `door_frame`, origin on the table under the shut door's centre line, x through the
  doorway) and its door (body and hinge `door`, panel geom `door_panel`) with the lever handle.
  `locked`: the keeper stops the bolt; otherwise it is drawn only."""
  wood, white, metal = "0.55 0.36 0.22 1", "0.92 0.91 0.88 1", "0.6 0.61 0.64 1"
  visual = collision_attrs("visual")
  height = DOOR_BOTTOM + 2 * DOOR_HALF[2] + FRAME_GAP
  jamb_y = DOOR_HALF[1] + FRAME_GAP + JAMB_HALF[1]
  frame = "".join(hinged.box_geom(h, p, white) for h, p in [
      ((JAMB_HALF[0], JAMB_HALF[1], height / 2), (0, jamb_y, height / 2)),
      ((JAMB_HALF[0], JAMB_HALF[1], height / 2), (0, -jamb_y, height / 2)),
      ((JAMB_HALF[0], jamb_y + JAMB_HALF[1], 0.02), (0, 0, height + 0.02)),
      ((0.09, JAMB_HALF[1], 0.006), (0, jamb_y, 0.006)), ((0.09, JAMB_HALF[1], 0.006), (0, -jamb_y, 0.006))])
  # Stop mouldings on the robot's side of the jambs: the shut door rests against them (its hinge limit).
  frame += "".join(hinged.box_geom((0.004, 0.008, height / 2), (-DOOR_HALF[0] - 0.004, s * (DOOR_HALF[1] - 0.004),
                                                                 height / 2), white) for s in (-1, 1))
  # The bolt lies in the door's mid-plane (x = 0 when shut); the keeper stands behind it.
  top = LEVER_HEIGHT + keeper_top(UNLOCK)
  wall = BOLT_HALF[0] + BOLT_PLAY
  keeper_y = (DOOR_HALF[1] + KEEPER_FROM_EDGE, DOOR_HALF[1] + BOLT_PROTRUSION + 0.006)
  for name, x, z in [("door_keeper", (wall, wall + KEEPER_DEPTH), (LEVER_HEIGHT - 0.03, top)),
                     ("door_keeper_lip", (wall - LIP_DEPTH, wall), (LEVER_HEIGHT + BOLT_HALF[2] + LIP_GAP, top))]:
    lo, hi = np.array([x[0], keeper_y[0], z[0]]), np.array([x[1], keeper_y[1], z[1]])
    frame += latch_box(name, (hi - lo) / 2, (hi + lo) / 2, KEEPER_COLLISION if locked else visual)
  door_center = np.array([0.0, DOOR_HALF[1], DOOR_BOTTOM + DOOR_HALF[2]])
  door = hinged.box_geom(DOOR_HALF, door_center, wood, "articulated", name="door_panel", mass=DOOR_MASS)
  # Drawn details: two inset panels on the robot's face, hinge knuckles and the lever's rose.
  door += "".join(hinged.box_geom((0.002, DOOR_HALF[1] - 0.05, 0.08), (-DOOR_HALF[0], DOOR_HALF[1], z),
                                  "0.48 0.31 0.19 1") for z in (DOOR_BOTTOM + 0.1, DOOR_BOTTOM + 0.34))
  door += "".join(hinged.box_geom((0.008, 0.006, 0.025), (0, -0.003, z), metal) for z in (0.07, 0.4))
  door += hinged.box_geom((0.003, 0.018, 0.03), LEVER_ORIGIN - np.array([0.003, 0.0, 0.0]), metal)
  door = hinged.hinged_body_xml("door", DOOR_PIVOT, DOOR_AXIS, (0.0, DOOR_RANGE), door + lever_xml(), damping=0.5)
  return f'<body name="door_frame" pos="0.4 0 {TABLE_Z}">{frame}{door}</body>'


class Door(hinged.SideDoorTask):
  """The door in its frame; the hand grasps the lever's bar (the graspable part is the lever)."""
  FIXTURE, PART = "door_frame", "door"
  PIVOT, AXIS = DOOR_PIVOT, DOOR_AXIS
  GRASP = GRASP
  # The fingers close across the bar in the vertical plane through the door's normal.
  CLOSING = np.array([0.0, 0.0, 1.0])
  SPAWN_LOW, SPAWN_HIGH = (0.38, -0.05), (0.44, 0.05)
  MAX_YAW = np.radians(15.0)
  LOCKED = True
  # The lever (body, grasp site) and its spindle (fixture frame, door shut; positive turns press it down).
  LEVER, LEVER_GRIP = "door_lever", "door_lever_handle"
  LEVER_PIVOT, LEVER_AXIS = LEVER_PIVOT, LEVER_AXIS

  def fixture_xml(self):
    return door_xml(self.LOCKED)

  def objects(self):
    return SceneObjects(worldbody=self.fixture_xml(), graspables=(Graspable(self.LEVER, self.LEVER_GRIP),))

  def lever_grasp(self, episode):
    """The hand's pose (position, quaternion) holding the lever's bar, and its approach direction, with the
    door at START_ANGLE and the lever up."""
    s = episode.task
    into_door = self.fixture_dir(episode, [1.0, 0.0, 0.0])
    approach = jnp.cos(APPROACH_PITCH) * into_door - jnp.sin(APPROACH_PITCH) * jnp.array([0.0, 0.0, 1.0])
    quat = fixtures.hand_quat(approach, self.fixture_dir(episode, self.CLOSING))
    turn = transforms.quat_from_axis_angle(s.hinge.axis, self.START_ANGLE)
    return (hinged.swing_point(s.hinge, s.grasp, self.START_ANGLE), hinged.swing_quat(s.hinge, quat, self.START_ANGLE),
            transforms.quat_rotate(turn, approach))

  def lever_frame(self, episode):
    """The lever's spindle, world frame, with the door shut."""
    return hinged.hinge_frame(episode.task.fixture_pos, episode.task.fixture_quat, self.LEVER_PIVOT, self.LEVER_AXIS)

  def handle_plan(self, episode, lever_turn: float, door_turns):
    """Grasp the lever's bar, turn the lever by `lever_turn` (rad; 0 skips it), then carry the hand round the
    door's hinge through the turns `door_turns` (rad, from START_ANGLE)."""
    pos, quat, approach = self.lever_grasp(episode)
    steps = [action(pos - PREGRASP * approach, 1.0, quat=quat), action(pos, 0.0, quat=quat)]
    if lever_turn:
      lever = self.lever_frame(episode)
      pos, quat = hinged.swing_point(lever, pos, lever_turn), hinged.swing_quat(lever, quat, lever_turn)
      steps.append(action(pos, 0.0, quat=quat))
    steps += hinged.arc_actions(episode.task.hinge, pos, quat, jnp.asarray(door_turns), 0.0)
    return pad_plan(steps, self.max_steps)


@register
class OpenDoor(Door):
  name = "open_door"
  variation_count = 1
  max_steps = 5

  def instructions(self, variation):
    self.check_variation(variation)
    return ("open the door", "grip the handle and push the door open", "use the handle to open the door")

  def evaluate(self, d, episode):
    return self.angle(d) > OPENED, episode

  def expert(self, episode):
    return self.handle_plan(episode, LEVER_RANGE, ARC)
