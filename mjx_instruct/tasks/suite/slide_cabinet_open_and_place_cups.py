"""slide_cabinet_open_and_place_cups: slide the named door of a cabinet open and put the cup inside
(RLBench `slide_cabinet_open_and_place_cups`).

A static cabinet (40 cm wide, 20 cm deep, 34 cm tall, drawn only, split in two halves by a divider) faces the
robot at a random spot with a yaw of +-15 degrees. Its front is closed by two 20 cm doors on slide joints
(0-20 cm), each with a vertical handle bar near the cabinet's middle; the left (+y) door slides out to the
left, the right one to the right. A free cup (pick_up_cup's) stands on the table in front of it at a random
spot and yaw. Variations: which half (left, right). Success: the chosen door has slid more than 6 cm, the
cup's base centre is inside that half (20 x 20 x 15 cm) and nothing is grasped.

The expert takes 10 macro steps: above the chosen handle, grip it top-down (the fingers closing along the
door), slide the door 16 cm out and let go, move up, then above the cup, grip the wall nearer the robot (the
fingers closing along the cabinet's depth: the palm, long along the closing axis, then points into the
cabinet and passes the opening narrow side first), lift the cup 6 cm, carry it in front of the opening, in,
and set it down on the cabinet's floor (the table).
Differences from RLBench: RLBench's scene model is not available; this design follows its task definition
(two sliding doors, `left_joint` / `right_joint`, a cup, a region inside). The doors slide outwards past the
cabinet's sides (not behind each other), so a gripped handle never passes the other door; the yaw is
+-15 degrees (RLBench: +-45), inside the arm's top-down workspace. Only the doors and handles collide (with
the gripper and the cup); the carcass is drawn only, and the cup stands on the table inside it. The scene
keeps the 16 nearest pairs of each collision type per substep.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.hinged import box_geom, facing_pose, handle_xml, mjcf_values
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite.pick_up_cup import CUP_HEIGHT, GRIP_BELOW_RIM, cup_xml, wall_radius

SIDES = ("left", "right")
SIDE_SIGN = (1.0, -1.0)                  # each side's half (and its door's sliding direction) along the cabinet's y
HALF = np.array([0.1, 0.2, 0.17])        # carcass half sizes; the front (-x) is the doors'
DOOR_HALF = np.array([0.005, 0.1, 0.165])
DOOR_X = -HALF[0] - DOOR_HALF[0] - 0.001  # door mid-plane, just in front of the carcass
DOOR_BOTTOM = 0.005                      # the doors' lower edge above the table
DOOR_TRAVEL = 0.2
HANDLE_Y = 0.07                          # handle bar from the door's centre towards the cabinet's middle
HANDLE_HEIGHT = 0.1                      # bar centre above the table
HANDLE_HALF = (0.008, 0.007, 0.02)
HANDLE_OUT = 0.045                       # bar centre in front of the door face: room for the palm
OPENED = 0.06
SLIDE = 0.16
GRIP_BELOW_CENTRE = 0.005                # TCP below the bar's centre: the palm clears the bar's top
SPAWN_LOW, SPAWN_HIGH = (0.38, -0.05), (0.42, 0.05)   # cabinet centre
MAX_YAW = np.radians(15.0)
# Cup spawn, world frame: the hand sliding a door passes 1.3 cm or more behind the cup's rim.
CUP_LOW, CUP_HIGH = (0.02, -0.2), (0.1, 0.2)
CUP_LIFT = 0.06                          # cup bottom above the table while carried
CUP_RELEASE = 0.01
CUP_INSIDE = np.array([-0.02, 0.09])     # where the cup goes in its half (sign of y per side), cabinet frame
CUP_FRONT_X = -0.2                       # cabinet-frame x in front of the opening, before carrying the cup in
REGION_Z = (-0.01, 0.15)                 # the cup's base centre, above the table (it sinks a little)


def _door_xml(side: str, sign: float) -> str:
  """Door `{side}_door` on slide joint `{side}_joint`, sliding towards its side; handle `{side}_door_handle`."""
  panel = box_geom(DOOR_HALF, (0, 0, 0), "0.75 0.72 0.65 1", "articulated", name=f"{side}_door_panel", mass=1.0)
  centre_z = DOOR_BOTTOM + DOOR_HALF[2]
  handle = handle_xml(f"{side}_door", (-DOOR_HALF[0] - HANDLE_OUT, -sign * HANDLE_Y, HANDLE_HEIGHT - centre_z),
                      HANDLE_HALF, (-HANDLE_OUT, 0.0, 0.0))
  return (f'<body name="{side}_door" pos="{mjcf_values((DOOR_X, sign * DOOR_HALF[1], centre_z))}">'
          f'<joint name="{side}_joint" type="slide" axis="0 {sign:g} 0" range="0 {DOOR_TRAVEL}" damping="20"/>'
          f'{panel}{handle}</body>')


def _cabinet_xml() -> str:
  """The cabinet (body `cabinet`, origin on the table under its centre, x away from the robot) and its doors."""
  dx, dy, dz = HALF
  t = 0.006
  wood = "0.55 0.38 0.25 1"
  panels = [((dx, dy, t), (0, 0, 2 * dz - t)), ((t, dy, dz), (dx - t, 0, dz)),   # top, back
            ((dx, t, dz), (0, dy - t, dz)), ((dx, t, dz), (0, -dy + t, dz)),    # sides
            ((dx, t, dz), (0, 0, dz))]                                          # divider
  carcass = "".join(box_geom(h, p, wood) for h, p in panels)
  doors = "".join(_door_xml(side, sign) for side, sign in zip(SIDES, SIDE_SIGN))
  return f'<body name="cabinet" pos="0.35 0 {TABLE_Z}">{carcass}{doors}</body>'


def wall_grasp(center, cup_yaw, hand_yaw, toward):
  """(TCP position (3,), hand yaw ()) for a top-down grasp centred on one wall of a cup (pick_up_cup's),
  with the hand yaw within pi/8 of `hand_yaw`; of the two walls across the closing axis, the one nearer the
  point `toward` (xy) is taken. `center` is the cup's base centre."""
  step = 2 * np.pi / 8
  # The fingers close along a wall's normal when the hand yaw is the cup's yaw + pi/2, modulo a wall step.
  yaw = hand_yaw + jnp.mod(cup_yaw + jnp.pi / 2 - hand_yaw + step / 2, step) - step / 2
  closing = jnp.array([jnp.sin(yaw), -jnp.cos(yaw), 0.0])   # the top-down hand's y axis
  height = CUP_HEIGHT - GRIP_BELOW_RIM
  options = center[None] + jnp.array([1.0, -1.0])[:, None] * wall_radius(height) * closing[None]
  near = jnp.argmin(jnp.linalg.norm(options[:, :2] - toward[None, :2], axis=-1))
  return options[near] + jnp.array([0.0, 0.0, height]), yaw


@struct.dataclass
class CabinetState:
  cabinet: jax.Array   # (3,) cabinet origin on the table
  yaw: jax.Array       # () cabinet yaw
  cup: jax.Array       # (3,) cup base centre at reset
  cup_yaw: jax.Array   # ()


@register
class SlideCabinetOpenAndPlaceCups(Task):
  name = "slide_cabinet_open_and_place_cups"
  variation_count = len(SIDES)
  max_steps = 11

  def objects(self):
    return SceneObjects(worldbody=_cabinet_xml() + cup_xml("cup"),
                        graspables=tuple(Graspable(f"{s}_door", f"{s}_door_handle") for s in SIDES)
                        + (Graspable("cup", "cup_grasp"),), max_geom_pairs=16)

  def setup(self, scene):
    super().setup(scene)
    self._slides = jnp.array([scene.joint_qpos(f"{s}_joint") for s in SIDES])
    self._cup = scene.body_id("cup")
    self._cup_qpos = scene.joint_qpos("cup")

  def instructions(self, variation):
    side = SIDES[self.check_variation(variation)]
    return (f"put cup in {side} cabinet", f"put the mug away in the {side} half of the cabinet",
            f"open the {side} side of the cabinet and put the cup away in it",
            f"grasping the {side} handle, open the cabinet, then pick up the cup and set it down inside the cabinet",
            f"slide open the {side} door on the cabinet and put away the mug")

  def sample(self, rng, variation, init):
    rng_cabinet, rng_cup, rng_cup_yaw = jax.random.split(rng, 3)
    cabinet, quat, yaw = facing_pose(rng_cabinet, SPAWN_LOW, SPAWN_HIGH, MAX_YAW, TABLE_Z)
    cup = jnp.append(jax.random.uniform(rng_cup, (2,), minval=jnp.array(CUP_LOW), maxval=jnp.array(CUP_HIGH)), TABLE_Z)
    cup_yaw = jax.random.uniform(rng_cup_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
    episode = place_body(init, self.scene.body_id("cabinet"), cabinet, quat)
    qpos = set_free_pose(episode.qpos, self._cup_qpos, cup, transforms.yaw_quat(cup_yaw))
    return episode.replace(qpos=qpos, task=CabinetState(cabinet=cabinet, yaw=yaw, cup=cup, cup_yaw=cup_yaw))

  def to_world(self, episode, local):
    s = episode.task
    return transforms.from_yaw_frame(s.cabinet, s.yaw, jnp.asarray(local, jnp.float32))

  def evaluate(self, d, episode):
    s = episode.task
    sign = jnp.asarray(SIDE_SIGN)[episode.variation]
    slid = d.qpos[self._slides[episode.variation]] > OPENED
    local = transforms.to_yaw_frame(s.cabinet, s.yaw, d.xpos[self._cup])
    inside = ((jnp.abs(local[0]) <= HALF[0]) & (sign * local[1] >= 0.0) & (sign * local[1] <= HALF[1])
              & (local[2] >= REGION_Z[0]) & (local[2] <= REGION_Z[1]))
    return slid & inside & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    return pad_plan(self.open_plan(episode, episode.variation) + self.place_plan(episode, episode.variation),
                    self.max_steps)

  def open_plan(self, episode, side):
    """Four actions: grip the handle of door `side` (index into SIDES), slide it SLIDE out, let go, back off."""
    s = episode.task
    sign = jnp.asarray(SIDE_SIGN)[side]
    grip = self.to_world(episode, jnp.array([DOOR_X - DOOR_HALF[0] - HANDLE_OUT, sign * (DOOR_HALF[1] - HANDLE_Y),
                                             HANDLE_HEIGHT - GRIP_BELOW_CENTRE]))
    slide = transforms.quat_rotate(transforms.yaw_quat(s.yaw), jnp.array([0.0, 1.0, 0.0])) * sign * SLIDE
    up = jnp.array([0.0, 0.0, 1.0])
    # The fingers close along the door (hand yaw = cabinet yaw) round the bar, coming down from above it and
    # leaving upwards, clear of the cup below.
    return [action(grip + 0.1 * up, 1.0, s.yaw), action(grip, 0.0, s.yaw),
            action(grip + slide, 1.0, s.yaw), action(grip + slide + 0.12 * up, 1.0, s.yaw)]

  def place_plan(self, episode, side):
    """Six actions: pick the cup up and set it down inside half `side` (index into SIDES)."""
    s = episode.task
    sign = jnp.asarray(SIDE_SIGN)[side]
    # The fingers close along the cabinet's depth (hand yaw = cabinet yaw + pi/2) on the cup wall nearer the
    # robot: the palm's long side then points into the cabinet, and only its narrow side must pass the opening.
    grasp, yaw = wall_grasp(s.cup, s.cup_yaw, s.yaw + jnp.pi / 2, self.to_world(episode, jnp.array([-1.0, 0.0, 0.0])))
    up = jnp.array([0.0, 0.0, 1.0])
    offset = grasp - s.cup   # TCP from the cup's base centre, fixed while the cup is held
    turn = transforms.yaw_quat(s.yaw + jnp.pi / 2 - yaw)
    # The hand turns to yaw cabinet + pi/2 for carrying, so the cup turns with it about its axis.
    carried = transforms.quat_rotate(turn, offset)
    inside = self.to_world(episode, jnp.array([CUP_INSIDE[0], sign * CUP_INSIDE[1], 0.0]))
    front = self.to_world(episode, jnp.array([CUP_FRONT_X, sign * CUP_INSIDE[1], 0.0]))
    carry_yaw = s.yaw + jnp.pi / 2
    return [action(grasp + 0.06 * up, 1.0, yaw), action(grasp, 0.0, yaw), action(grasp + CUP_LIFT * up, 0.0, yaw),
            action(front + carried + CUP_LIFT * up, 0.0, carry_yaw),
            action(inside + carried + CUP_LIFT * up, 0.0, carry_yaw),
            action(inside + carried + CUP_RELEASE * up, 1.0, carry_yaw)]
