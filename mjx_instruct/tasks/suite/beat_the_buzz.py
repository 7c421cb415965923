"""beat_the_buzz: slide the wand's ring along the bar without touching it (RLBench `beat_the_buzz`).

A static base box (10 x 35 x 10 cm) carries two posts (1 cm thick) and a horizontal bar (1 cm
thick, 25 cm long) 29 cm above the table. A wand floats with its ring (an octagon of eight 8 mm
capsules, 5 cm across their centre lines, 3.8 cm clear inside) around the bar's axis, 10 cm from
its centre, and its 30 cm handle level and square to the bar, pointing towards the robot. The
layout is placed at a random spot with the handle within +-45 degrees of straight towards the
robot. One variation. Success: the ring's centre is in the far-end region (9 to 11.5 cm past
the bar's centre, short of the far post at 12.5 cm), the ring has not touched the bar or a post
during the episode, and nothing is grasped.

Touching is a latched flag in the task state, tested after every macro step on the ring's path
since the previous one: eight poses interpolated from the previous step's ring pose to the new
one (the controller moves along the straight line between them), each ring capsule against the
bar's and the posts' axes (segment-to-segment distances below the sum of the radii).

The expert comes down on the handle from 8 cm above, 20 cm from the ring's centre, grips it
across (the wand is welded to the hand), slides it 20 cm along the bar in one straight step and
lets go there.
Differences from RLBench: the wand floats in place until grasped and after it is let go (gravity
compensation on its body and damping on its free joint), centred on the bar, so the expert
skips RLBench's 1 cm drop after the grasp and grips the handle top-down instead of tilted 21
degrees; only the handle collides, with the finger pads and palm (the ring, bar, posts and base
collide with nothing, so the scene adds no other contact pairs), and touching is the geometric
test above instead of RLBench's thin fail region (1 cm around the bar), which ends the episode;
here a touched episode runs on but can no longer succeed. The layout's yaw is limited as above
(RLBench: +-180 degrees) so that the handle stays reachable along the whole slide.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

WORKSPACE_LOW, WORKSPACE_HIGH = (0.05, -0.25), (0.32, 0.25)
MAX_YAW = np.pi / 4
BASE_HALF = (0.05, 0.175, 0.05)
BAR_Z = 0.29                  # bar axis above the table
BAR_HALF_LENGTH = 0.125       # the posts stand at its ends
BAR_RADIUS = 0.005            # bar and posts
RING_RADIUS = 0.025           # centre lines of the ring's capsules, at their ends
RING_TUBE = 0.004             # the ring's capsule radius
RING_SIDES = 8
HANDLE_HALF_LENGTH, HANDLE_HALF_WIDTH = 0.15, 0.008
GRASP_ALONG = 0.20            # grasp point from the ring's centre, along the handle
PRE_GRASP = 0.08
RING_START = -0.10            # ring centre along the bar (task y) at reset
SLIDE = 0.20
FAR_REGION = (0.09, 0.115)    # success: the ring centre's position along the bar
SWEEP_SAMPLES = 8             # ring poses tested on the path of each macro step
# Task frame: origin on the table under the bar's centre, the bar along y. The wand's frame is the
# task's, moved to the ring's centre: the ring lies in its x-z plane, the handle along -x.
_ANGLES = 2 * np.pi * (np.arange(RING_SIDES) + 0.5) / RING_SIDES
RING_VERTICES = RING_RADIUS * np.stack([np.cos(_ANGLES), np.zeros(RING_SIDES), np.sin(_ANGLES)], axis=-1)
# The frame's axes as segments (task frame): the bar, then the two posts from the base's top to it.
FRAME_SEGMENTS = np.array([[[0.0, -BAR_HALF_LENGTH, BAR_Z], [0.0, BAR_HALF_LENGTH, BAR_Z]],
                           [[0.0, -BAR_HALF_LENGTH, 2 * BASE_HALF[2]], [0.0, -BAR_HALF_LENGTH, BAR_Z]],
                           [[0.0, BAR_HALF_LENGTH, 2 * BASE_HALF[2]], [0.0, BAR_HALF_LENGTH, BAR_Z]]])
_METAL = "0.7 0.72 0.75 1"


def segment_distance(p1, q1, p2, q2):
  """Closest distance between segments p1-q1 and p2-q2 ([..., 3] each, broadcast; none degenerate)."""
  d1, d2, r = q1 - p1, q2 - p2, p1 - p2
  a, e, b = jnp.sum(d1 * d1, -1), jnp.sum(d2 * d2, -1), jnp.sum(d1 * d2, -1)
  c, f = jnp.sum(d1 * r, -1), jnp.sum(d2 * r, -1)
  denom = a * e - b * b
  # Parallel segments (denom 0) may take any point of the first; its start is as good as any.
  s = jnp.where(denom > 1e-12, jnp.clip((b * f - c * e) / jnp.maximum(denom, 1e-12), 0.0, 1.0), 0.0)
  t = (b * s + f) / e
  t_clamped = jnp.clip(t, 0.0, 1.0)
  s = jnp.where(t == t_clamped, s, jnp.clip((t_clamped * b - c) / a, 0.0, 1.0))
  gap = (p1 + s[..., None] * d1) - (p2 + t_clamped[..., None] * d2)
  return jnp.linalg.norm(gap, axis=-1)


@struct.dataclass
class BuzzState:
  origin: jax.Array     # (3,) task origin on the table
  yaw: jax.Array        # () task yaw
  wand_pos: jax.Array   # (3,) the wand's pose at the last evaluation, where the next path check starts
  wand_quat: jax.Array  # (4,)
  touched: jax.Array    # () bool, latched: the ring has touched the bar or a post


def _task_point(origin, yaw, p):
  return transforms.from_yaw_frame(origin, yaw, jnp.asarray(p, jnp.float32))


@register
class BeatTheBuzz(Task):
  name = "beat_the_buzz"
  variation_count = 1
  max_steps = 5

  def objects(self):
    visual = collision_attrs("visual")
    bx, by, bz = BASE_HALF
    posts = "".join(
        f'<geom type="capsule" size="{BAR_RADIUS}" fromto="{" ".join(map(str, a))} {" ".join(map(str, b))}" '
        f'rgba="{_METAL}" {visual}/>' for a, b in FRAME_SEGMENTS)
    frame = (f'<body name="buzz_frame" pos="0 0 {TABLE_Z}">'
             f'<geom type="box" size="{bx} {by} {bz}" pos="0 0 {bz}" rgba="0.2 0.25 0.35 1" {visual}/>{posts}</body>')
    ring = "".join(
        f'<geom type="capsule" size="{RING_TUBE}" fromto="{" ".join(f"{v:.5f}" for v in a)} '
        f'{" ".join(f"{v:.5f}" for v in b)}" mass="0.004" rgba="0.85 0.65 0.2 1" {visual}/>'
        for a, b in zip(RING_VERTICES, np.roll(RING_VERTICES, -1, axis=0)))
    # The handle starts at the ring's side, where the octagon's edge crosses the wand's -x axis.
    handle_start = RING_RADIUS * np.cos(np.pi / RING_SIDES)
    handle = (f'<geom name="wand_handle" type="box" '
              f'size="{HANDLE_HALF_LENGTH} {HANDLE_HALF_WIDTH} {HANDLE_HALF_WIDTH}" '
              f'pos="{-handle_start - HANDLE_HALF_LENGTH:.5f} 0 0" mass="0.05" rgba="0.15 0.15 0.15 1" '
              f'contype="0" conaffinity="{CONTYPE["gripper"]}"/>')
    wand = (f'<body name="wand" pos="0 {RING_START} {TABLE_Z + BAR_Z}" gravcomp="1">'
            '<joint name="wand" type="free" damping="0.5"/>' + ring + handle +
            f'<site name="wand_grasp" pos="{-GRASP_ALONG} 0 0" size="0.004" rgba="0 0 0 0" group="4"/></body>')
    return SceneObjects(worldbody=frame + wand, graspables=(Graspable("wand", "wand_grasp"),))

  def setup(self, scene):
    super().setup(scene)
    self._frame = scene.body_id("buzz_frame")
    self._wand = scene.body_id("wand")
    self._wand_qpos = scene.joint_qpos("wand")

  def instructions(self, variation):
    self.check_variation(variation)
    return ("beat the buzz",
            "slide the ring along the pole without allowing them to touch",
            "slide the ring along the metal pole, avoiding contact between them",
            "slide the ring from one end of the pole to the other without allowing them to touch",
            "slide the ring from one end of the pole to the other, avoiding contact between them",
            "move the ring from one end of the pole to the other, maintaining a gap between them",
            "move the ring from end of the pole to the other whilst maintaining separation between them")

  def sample(self, rng, variation, init):
    rng_yaw, rng_xy = jax.random.split(rng)
    yaw = jax.random.uniform(rng_yaw, (), minval=-MAX_YAW, maxval=MAX_YAW)
    quat = transforms.yaw_quat(yaw)
    # The origin is drawn so that the grasp point lies in the workspace at both ends of the slide.
    hand = jnp.asarray([[-GRASP_ALONG, RING_START, BAR_Z], [-GRASP_ALONG, RING_START + SLIDE, BAR_Z]], jnp.float32)
    hand_xy = transforms.quat_rotate(quat[None], hand)[:, :2]
    low = jnp.asarray(WORKSPACE_LOW) - jnp.min(hand_xy, axis=0)
    high = jnp.asarray(WORKSPACE_HIGH) - jnp.max(hand_xy, axis=0)
    origin = jnp.append(jax.random.uniform(rng_xy, (2,), minval=low, maxval=high), TABLE_Z)
    wand = _task_point(origin, yaw, [0.0, RING_START, BAR_Z])
    episode = place_body(init, self._frame, origin, quat)
    return episode.replace(qpos=set_free_pose(episode.qpos, self._wand_qpos, wand, quat),
                           task=BuzzState(origin=origin, yaw=yaw, wand_pos=wand, wand_quat=quat,
                                          touched=jnp.bool_(False)))

  def evaluate(self, d, episode):
    s = episode.task
    pos, quat = d.xpos[self._wand], d.xquat[self._wand]
    # The ring's path since the last evaluation, as poses interpolated between the two (nlerp).
    quat = jnp.where(jnp.dot(quat, s.wand_quat) < 0, -quat, quat)
    fractions = jnp.linspace(0.0, 1.0, SWEEP_SAMPLES)[:, None]
    path_pos = s.wand_pos + fractions * (pos - s.wand_pos)
    path_quat = transforms.quat_normalize(s.wand_quat + fractions * (quat - s.wand_quat))
    ring = path_pos[:, None] + transforms.quat_rotate(path_quat[:, None], jnp.asarray(RING_VERTICES, jnp.float32))
    frame = _task_point(s.origin, s.yaw, FRAME_SEGMENTS)
    distance = segment_distance(ring[:, :, None], jnp.roll(ring, -1, axis=1)[:, :, None],
                                frame[None, None, :, 0], frame[None, None, :, 1])
    touched = s.touched | jnp.any(distance < RING_TUBE + BAR_RADIUS)
    along = transforms.to_yaw_frame(s.origin, s.yaw, pos)[1]
    at_far_end = (along >= FAR_REGION[0]) & (along <= FAR_REGION[1])
    success = at_far_end & ~touched & (self.attached_body(d) < 0)
    return success, episode.replace(task=s.replace(wand_pos=pos, wand_quat=quat, touched=touched))

  def expert(self, episode):
    return pad_plan(slide_actions(episode.task), self.max_steps)


def slide_actions(s: BuzzState, slide: float = SLIDE, drop: float = 0.0, release: float = 1.0):
  """The expert's macro steps: `slide` is how far the ring goes along the bar, `drop` how far below the bar's
  axis the hand takes it there, `release` the gripper command at the end."""
  grasp_point = _task_point(s.origin, s.yaw, [-GRASP_ALONG, RING_START, BAR_Z])
  end = _task_point(s.origin, s.yaw, [-GRASP_ALONG, RING_START + slide, BAR_Z - drop])
  # The fingers close across the handle, along the bar.
  return [action(grasp_point + jnp.array([0.0, 0.0, PRE_GRASP]), 1.0, s.yaw), action(grasp_point, 0.0, s.yaw),
          action(end, release, s.yaw)]
