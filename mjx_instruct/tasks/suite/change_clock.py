"""change_clock: turn the clock's crank until the minute hand shows a quarter past (RLBench `change_clock`).

A static clock facing the robot at a random spot with a yaw of +-10 degrees: a round face (Ø20 cm, 1.3 cm thick,
drawn as a 16-sided disc of turned boxes in a dark rim, with twelve hour marks; RLBench's is Ø33 cm) on a
post and a base plate, its centre 29 cm above the table and tilted back 55 degrees (RLBench's stands vertical).
At the face's centre a crank (2.2 x 2.2 x 2.8 cm box, 50 g; RLBench: a Ø3.2 x 2.4 cm cylinder) turns on an
unlimited, damped hinge about the face's normal, positive clockwise as seen from the front, and carries the
minute hand (7.5 cm, drawn only), which starts at 12; a fixed hour hand points at 12. Only the crank collides
(drawn-only face: fewer contacts). Variations: 1. Success: the crank has turned 90 +- 10 degrees clockwise, the minute
hand at the 3 ("12.15"); RLBench checks that the hand's tip is in a 3 x 3 x 1 cm box 13 cm from the centre,
about +-7 degrees. A hand turned too far, too little or the wrong way fails.

The expert (RLBench's waypoints) comes 7 cm out along the crank's axis, pitched 55 degrees down, moves onto the
crank and closes on it (the grasp attaches it, as RLBench attaches grasped parts), rolls the hand 90 degrees
clockwise about the axis, which turns the crank with it, opens, and backs off along the axis. It grasps with the
hand level, joint 7 within a radian of its lower limit, so the clockwise roll turns joint 7 back towards its middle.
Differences from RLBench: the clock is smaller, and tilted back so that its crank is in the arm's reach along its
axis. 55 degrees, not 45: pitched 45 degrees down at this reach, the hand sits at the wrist's singularity (joint 6
at pi, joints 5 and 7 in line), where IK drifts the arm through its null space; the 7 cm approach then swept the
hand up to 20 cm sideways and knocked a finger pad against the crank, so 7-16% of the grasps failed. At 55
degrees joint 6 stays below 3 rad (0.15 rad or more from it). RLBench's spawn region and yaw are not in our notes,
so the clock stands in a 4 x 8 cm region facing the robot, yaw +-10 degrees.
"""

import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks import fixtures, hinged
from mjx_instruct.tasks.base import action, pad_plan
from mjx_instruct.tasks.registry import register

TILT = np.radians(55.0)                                   # the face's normal, up from the horizontal
FACE_NORMAL = np.array([-np.cos(TILT), 0.0, np.sin(TILT)])  # towards the robot and up
FACE_UP = np.array([np.sin(TILT), 0.0, np.cos(TILT)])       # from the centre towards 12, in the face's plane
FACE_LEFT = np.array([0.0, 1.0, 0.0])                       # towards 9 (the robot's left)
FACE_CENTRE = np.array([0.0, 0.0, 0.29])                    # clock frame: origin at its base, x into it
FACE_RADIUS, FACE_HALF_THICK = 0.1, 0.0065
CRANK_HALF = np.array([0.011, 0.011, 0.014])              # across, across, along the face's normal
# The crank stands on the face, 1 mm clear of it; the TCP at its centre leaves the fingertips 5 mm off the face.
CRANK = FACE_CENTRE + (FACE_HALF_THICK + 0.001 + CRANK_HALF[2]) * FACE_NORMAL
CRANK_AXIS = -FACE_NORMAL                                 # into the face: positive turns are clockwise from the front
MINUTE_HAND_LENGTH = 0.075
TARGET, TOLERANCE = np.radians(90.0), np.radians(10.0)
TURN = np.radians(90.0)
PREGRASP = 0.07
GRASP_DEPTH = 0.007
FACE_TILT_EULER = (0.0, -(np.pi / 2 - TILT), 0.0)         # box x along FACE_UP, y along FACE_LEFT, z along the normal


def _face_euler(spin):
  """Euler angles of a box in the face's plane, turned `spin` rad anticlockwise (seen from the front)."""
  return (0.0, -(np.pi / 2 - TILT), spin)


def _on_face(up, left, out):
  """Clock-frame point `up` towards 12, `left` towards 9 and `out` along the normal from the face's centre."""
  return FACE_CENTRE + up * FACE_UP + left * FACE_LEFT + out * FACE_NORMAL


def clock_xml() -> str:
  """The clock (body `clock`, origin at its base centre, x into it) and its crank (body and hinge `clock_crank`,
  grasp site `clock_crank_handle`) carrying the minute hand."""
  white, rim, black, wood = "0.95 0.94 0.9 1", "0.3 0.2 0.12 1", "0.05 0.05 0.05 1", "0.45 0.3 0.18 1"
  # Eight bars across the centre, 22.5 degrees apart and tan(11.25 degrees) as wide as long, draw a regular
  # 16-sided disc whose inner radius is the bars' half length.
  disc = lambda radius, half_thick, out, rgba: "".join(
      hinged.box_geom((radius, radius * np.tan(np.pi / 16), half_thick), _on_face(0.0, 0.0, out), rgba,
                      euler=_face_euler(k * np.pi / 8)) for k in range(8))
  body = disc(FACE_RADIUS * 0.95, FACE_HALF_THICK, 0.0, white)
  body += disc(FACE_RADIUS, 0.012, -FACE_HALF_THICK - 0.006, rim)   # the case, behind the face and round its edge
  for hour in range(12):
    angle = hour * np.pi / 6   # clockwise from 12
    mark = (0.008, 0.002, 0.0005) if hour % 3 == 0 else (0.005, 0.0015, 0.0005)
    at = _on_face(0.08 * np.cos(angle), -0.08 * np.sin(angle), FACE_HALF_THICK + 0.0005)
    body += hinged.box_geom(mark, at, black, euler=_face_euler(-angle))
  # The hour hand, fixed at 12, just under the minute hand.
  body += hinged.box_geom((0.025, 0.003, 0.0005), _on_face(0.022, 0.0, FACE_HALF_THICK + 0.0005), black,
                          euler=FACE_TILT_EULER)
  # The stand: a post from the base plate up behind the face, and the plate as its feet.
  post_top = FACE_CENTRE[2] - 0.02
  body += hinged.box_geom((0.02, 0.03, post_top / 2), (0.05, 0.0, post_top / 2), wood)
  body += hinged.box_geom((0.08, 0.1, 0.01), (0.03, 0.0, 0.01), wood)
  # The crank's body frame sits on the hinge with the clock's orientation, so its geoms are in clock coordinates.
  minute_hand = hinged.box_geom((MINUTE_HAND_LENGTH / 2, 0.0025, 0.0005),
                                _on_face(MINUTE_HAND_LENGTH / 2 - 0.01, 0.0, FACE_HALF_THICK + 0.0015) - CRANK,
                                black, euler=FACE_TILT_EULER)
  crank = (f'<body name="clock_crank" pos="{hinged.mjcf_values(CRANK)}">'
           f'<joint name="clock_crank" type="hinge" axis="{hinged.mjcf_values(CRANK_AXIS)}" limited="false" '
           f'damping="0.3" '
           f'frictionloss="0.02" armature="0.01"/>'
           + hinged.box_geom(CRANK_HALF, (0.0, 0.0, 0.0), "0.7 0.6 0.2 1", "articulated", name="clock_crank",
                             mass=0.05, euler=FACE_TILT_EULER)
           + minute_hand + hinged.site_xml("clock_crank_handle", (0.0, 0.0, 0.0)) + '</body>')
  return f'<body name="clock" pos="0.35 0 {TABLE_Z}">{body}{crank}</body>'


@register
class ChangeClock(hinged.HingedTask):
  name = "change_clock"
  variation_count = 1
  max_steps = 4
  FIXTURE, PART = "clock", "clock_crank"
  PIVOT, AXIS = CRANK, CRANK_AXIS
  GRASP = CRANK
  SPAWN_LOW, SPAWN_HIGH = (0.33, -0.04), (0.37, 0.04)
  MAX_YAW = np.radians(10.0)

  def fixture_xml(self):
    return clock_xml()

  def instructions(self, variation):
    self.check_variation(variation)
    return ("change the clock to show time 12.15", "adjust the time to 12.15", "change the clock to 12.15",
            "set the clock to 12.15", "turn the knob on the back of the clock until the time shows 12.15",
            "rotate the wheel on the clock to make it show 12.15", "make the clock say 12.15",
            "turn the knob on the back of the clock 90 degrees")

  def evaluate(self, d, episode):
    return jnp.abs(self.angle(d) - TARGET) < TOLERANCE, episode

  def expert(self, episode):
    return self.turn_crank(episode, TURN)

  def turn_crank(self, episode, turn):
    """Grasp the crank along its axis, roll the hand by `turn` (rad, clockwise seen from the front), let go and
    back off."""
    # The TCP stops 7 mm past the crank's centre, so the pads cover more of it (the face does not collide).
    crank, normal = self.to_world(episode, CRANK - GRASP_DEPTH * FACE_NORMAL), self.fixture_dir(episode, FACE_NORMAL)
    left = self.fixture_dir(episode, FACE_LEFT)
    # A clockwise turn seen from the front is a negative turn about the normal, which points at the viewer.
    level, rolled = fixtures.axial_quat(normal, left, 0.0), fixtures.axial_quat(normal, left, -turn)
    return pad_plan([action(crank + PREGRASP * normal, 1.0, quat=level), action(crank, 0.0, quat=level),
                     action(crank, 1.0, quat=rolled), action(crank + PREGRASP * normal, 1.0, quat=rolled)],
                    self.max_steps)
