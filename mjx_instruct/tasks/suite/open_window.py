"""open_window: turn the left casement's lever handle and push the casement open (RLBench `open_window`).

A low casement window stands on the table facing the robot, its centre at a random spot 0.38-0.44 m out and
1-11 cm to the robot's right (so that the left casement's handle is in front of the arm), with a yaw of +-15
degrees (RLBench: +-45). Its frame (sill, head and two jambs, 6 cm deep, drawn only) holds two casements, each a
glazed sash 20 x 1.5 x 30 cm with its bottom 5 cm above the table (RLBench's window is larger; scaled down so
that the handle is in the arm's reach). The right casement is drawn only and stays shut. The left casement (the
robot's left, +y; 1.0 kg) hangs on a vertical hinge at its outer edge and opens away from the robot, range 0-70
degrees. Its lever handle is open_door's lever mirrored: a 10 cm bar (1.6 x 1.6 cm section, 5.5 cm off the
sash's face, its spindle 20 cm above the table and 4.5 cm from the sash's free edge, at the meeting stiles; 0.1
kg) that points towards the casement's hinge and turns 0-30 degrees about the sash's normal, pressing its free
end down; a weak spring holds it up. RLBench's handle must turn past 80 degrees; the grasped hand rolls with the
lever about the spindle while tilted 45 degrees down, and we keep open_door's 30 degree lever, a roll the wrist
makes reliably.

The lock is mechanical, as open_door's (RLBench switches the casement hinge's lock from the handle's angle): the
lever carries a latch bolt that pokes 1.6 cm past the sash's free edge into a keeper behind the right casement's
meeting stile, so the shut casement swings no more than about 1.5 degrees away. Pressing the lever down lifts the
bolt, and past 22 degrees it clears the keeper's top. The keeper's lip traps a bolt pushed against it (a loaded
latch binds): the lever must be down before the casement is pushed. Bolt and keeper collide only with each other.

Variations: 1. The expert waits 9 cm in front of the lever's bar, pointing at the window and tilted 45 degrees
down, comes in with open fingers straddling the bar and closes them (which attaches the lever, a weld), rolls the
hand 30 degrees about the spindle, pressing the lever down to its stop, and carries it round the casement's hinge
in two macro steps to 45 degrees (RLBench's expert: grasp, rotate the handle, swing the window open). Success:
the left casement has opened more than 30 degrees (RLBench's test).
"""

import numpy as np

from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks import hinged
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import open_door
from mjx_instruct.tasks.suite.open_door import (BOLT_COLLISION, BOLT_HALF, BOLT_PLAY, BOLT_PROTRUSION,
                                                KEEPER_COLLISION, KEEPER_DEPTH, KEEPER_FROM_EDGE, LEVER_GRASP,
                                                LEVER_HALF_SECTION, LEVER_HEIGHT, LEVER_INSET, LEVER_LENGTH,
                                                LEVER_RANGE, LEVER_STANDOFF, LIP_DEPTH, LIP_GAP, UNLOCK)

# Fixture frame: origin on the table under the meeting stiles of the shut casements, x through the window (away
# from the robot), y to the robot's left.
SASH_HALF = np.array([0.0075, 0.1, 0.15])     # thickness (x), width (y), height (z)
SASH_BOTTOM = 0.05                            # the sill's top, under a small gap
SASH_MASS = 1.0
MEETING_GAP = 0.003                           # from the centre line to each casement's free edge
SASH_PIVOT = np.array([0.0, MEETING_GAP + 2 * SASH_HALF[1], 0.0])  # the left casement's outer edge, mid-thickness
SASH_AXIS = np.array([0.0, 0.0, 1.0])         # positive angles swing the free edge away from the robot
SASH_RANGE = np.radians(70.0)
FRAME_GAP = 0.004                             # between the casements' outer edges and the frame
FRAME_DEPTH = 0.03                            # half depth (x) of the frame's members
FRAME_WIDTH = 0.02                            # half width of the jambs and the head
STILE = 0.02                                  # width of the sash's drawn stiles and rails

# The mirror image of open_door's lever: it points from its spindle towards the casement's hinge (+y), so
# turning it about -x presses its free end down.
LEVER_AXIS = np.array([-1.0, 0.0, 0.0])
# The lever's body origin: on the spindle, at the sash's face (sash body frame: origin on the hinge line).
LEVER_ORIGIN = np.array([-SASH_HALF[0], -(2 * SASH_HALF[1] - LEVER_INSET), LEVER_HEIGHT])
LEVER_PIVOT = SASH_PIVOT + LEVER_ORIGIN
GRASP = LEVER_PIVOT + np.array([-LEVER_STANDOFF, LEVER_GRASP, 0.0])

OPENED = np.radians(30.0)
ARC = np.radians([22.5, 45.0])

GLASS, WHITE, METAL = "0.72 0.86 0.95 0.45", "0.93 0.93 0.9 1", "0.72 0.73 0.76 1"


def lever_xml() -> str:
  """The lever handle (body and hinge `left_handle`, bar geom and grasp site `left_handle_grip`) with its bolt,
  in the left casement's body frame."""
  bar_center = np.array([-LEVER_STANDOFF, (LEVER_LENGTH - LEVER_HALF_SECTION) / 2, 0.0])
  bar_half = np.array([LEVER_HALF_SECTION, (LEVER_LENGTH + LEVER_HALF_SECTION) / 2, LEVER_HALF_SECTION])
  bolt_center = np.array([SASH_HALF[0], -(LEVER_INSET + BOLT_PROTRUSION - BOLT_HALF[1]), 0.0])
  geoms = (
      hinged.box_geom(bar_half, bar_center, METAL, "articulated", name="left_handle_grip")
      + hinged.box_geom((LEVER_STANDOFF / 2, 0.006, 0.006), (-LEVER_STANDOFF / 2, 0, 0), METAL)   # spindle
      + open_door.latch_box("left_window_bolt", BOLT_HALF, bolt_center, BOLT_COLLISION)
      + hinged.site_xml("left_handle_grip", (-LEVER_STANDOFF, LEVER_GRASP, 0.0)))
  # As open_door's lever: the mass sits on the spindle, and a weak spring holds the lever up.
  return (f'<body name="left_handle" pos="{hinged.mjcf_values(LEVER_ORIGIN)}">'
          f'<joint name="left_handle" type="hinge" axis="{hinged.mjcf_values(LEVER_AXIS)}" range="0 {LEVER_RANGE:.6g}" '
          f'stiffness="2" damping="0.3" armature="0.002" solreflimit="0.005 1"/>'
          f'<inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>{geoms}</body>')


def sash_details(center_y: float) -> str:
  """Drawn stiles and rails round a sash's glass, slightly proud of it, in the frame of its body (centred on
  `center_y`)."""
  proud = SASH_HALF[0] + 0.001
  mid_z = SASH_BOTTOM + SASH_HALF[2]
  members = [((proud, STILE / 2, SASH_HALF[2]), (0, center_y + s * (SASH_HALF[1] - STILE / 2), mid_z)) for s in (-1, 1)]
  members += [((proud, SASH_HALF[1], STILE / 2), (0, center_y, mid_z + s * (SASH_HALF[2] - STILE / 2)))
              for s in (-1, 1)]
  return "".join(hinged.box_geom(h, p, WHITE) for h, p in members)


def window_xml(locked: bool = True) -> str:
  """The frame (body `window_frame`, origin on the table under the meeting stiles) with the drawn right casement
  and the left casement (body and hinge `left_window`, sash geom `left_window_sash`) with its lever handle.
  `locked`: the keeper stops the bolt; otherwise it is drawn only."""
  width = MEETING_GAP + 2 * SASH_HALF[1] + FRAME_GAP     # from the centre line to a jamb's inner face
  top = SASH_BOTTOM + 2 * SASH_HALF[2] + FRAME_GAP
  jamb_y = width + FRAME_WIDTH
  frame = "".join(hinged.box_geom(h, p, WHITE) for h, p in [
      ((FRAME_DEPTH, FRAME_WIDTH, (top + 2 * FRAME_WIDTH) / 2), (0, jamb_y, (top + 2 * FRAME_WIDTH) / 2)),
      ((FRAME_DEPTH, FRAME_WIDTH, (top + 2 * FRAME_WIDTH) / 2), (0, -jamb_y, (top + 2 * FRAME_WIDTH) / 2)),
      ((FRAME_DEPTH, jamb_y + FRAME_WIDTH, FRAME_WIDTH), (0, 0, top + FRAME_WIDTH)),
      ((FRAME_DEPTH + 0.015, jamb_y + FRAME_WIDTH, (SASH_BOTTOM - 0.004) / 2), (-0.015, 0, (SASH_BOTTOM - 0.004) / 2))])
  # Stop beads on the robot's side of the jambs and head: the shut casements rest against them.
  frame += "".join(hinged.box_geom((0.004, 0.006, top / 2), (-SASH_HALF[0] - 0.004, s * (width - 0.006), top / 2),
                                   WHITE) for s in (-1, 1))
  # The right casement, drawn only: glass, sash and a lever that points to its own hinge.
  right_y = -(MEETING_GAP + SASH_HALF[1])
  frame += hinged.box_geom(SASH_HALF, (0, right_y, SASH_BOTTOM + SASH_HALF[2]), GLASS) + sash_details(right_y)
  right_spindle = np.array([-SASH_HALF[0], -(MEETING_GAP + LEVER_INSET), LEVER_HEIGHT])
  frame += hinged.box_geom((LEVER_STANDOFF / 2, 0.006, 0.006), right_spindle - (LEVER_STANDOFF / 2, 0, 0), METAL)
  frame += hinged.box_geom((LEVER_HALF_SECTION, LEVER_LENGTH / 2, LEVER_HALF_SECTION),
                           right_spindle - (LEVER_STANDOFF, LEVER_LENGTH / 2, 0), METAL)
  # The keeper stands behind the right casement's meeting stile, past the left casement's free edge; the bolt
  # lies in the sash's mid-plane (x = 0 when shut).
  keeper_top = LEVER_HEIGHT + open_door.keeper_top(UNLOCK)
  wall = BOLT_HALF[0] + BOLT_PLAY
  keeper_y = (MEETING_GAP - BOLT_PROTRUSION - 0.006, MEETING_GAP - KEEPER_FROM_EDGE)
  for name, x, z in [("left_window_keeper", (wall, wall + KEEPER_DEPTH), (LEVER_HEIGHT - 0.03, keeper_top)),
                     ("left_window_keeper_lip", (wall - LIP_DEPTH, wall),
                      (LEVER_HEIGHT + BOLT_HALF[2] + LIP_GAP, keeper_top))]:
    lo, hi = np.array([x[0], keeper_y[0], z[0]]), np.array([x[1], keeper_y[1], z[1]])
    frame += open_door.latch_box(name, (hi - lo) / 2, (hi + lo) / 2,
                                  KEEPER_COLLISION if locked else collision_attrs("visual"))
  # The left casement: one colliding box (drawn as its glass) carries the mass; stiles, rails, hinge knuckles
  # and the lever's rose are drawn.
  left_y = -SASH_HALF[1]
  sash = hinged.box_geom(SASH_HALF, (0, left_y, SASH_BOTTOM + SASH_HALF[2]), GLASS, "articulated",
                         name="left_window_sash", mass=SASH_MASS)
  sash += sash_details(left_y)
  sash += "".join(hinged.box_geom((0.008, 0.005, 0.02), (0, 0.002, z), METAL) for z in (0.1, 0.3))
  sash += hinged.box_geom((0.003, 0.015, 0.025), LEVER_ORIGIN - np.array([0.003, 0.0, 0.0]), METAL)
  sash = hinged.hinged_body_xml("left_window", SASH_PIVOT, SASH_AXIS, (0.0, SASH_RANGE), sash + lever_xml(),
                                damping=0.5)
  return f'<body name="window_frame" pos="0.4 0 {TABLE_Z}">{frame}{sash}</body>'


class Window(open_door.Door):
  """The window; the hand grasps the left casement's lever (the graspable part is the lever)."""
  FIXTURE, PART = "window_frame", "left_window"
  PIVOT, AXIS = SASH_PIVOT, SASH_AXIS
  GRASP = GRASP
  SPAWN_LOW, SPAWN_HIGH = (0.38, -0.11), (0.44, -0.01)
  MAX_YAW = np.radians(15.0)
  LEVER, LEVER_GRIP = "left_handle", "left_handle_grip"
  LEVER_PIVOT, LEVER_AXIS = LEVER_PIVOT, LEVER_AXIS

  def fixture_xml(self):
    return window_xml(self.LOCKED)


@register
class OpenWindow(Window):
  name = "open_window"
  variation_count = 1
  max_steps = 5

  def instructions(self, variation):
    self.check_variation(variation)
    return ("open left window", "rotate the handle to unlock the left window, then open it",
            "push the left window open", "use the handle to open the left window")

  def evaluate(self, d, episode):
    return self.angle(d) > OPENED, episode

  def expert(self, episode):
    return self.handle_plan(episode, LEVER_RANGE, ARC)
