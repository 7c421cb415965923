"""setup_checkers: put the checkers taken off the board back on their starting squares (RLBench `setup_checkers`).

A static board (42 x 42 x 2.2 cm, 8 x 8 squares of 4.8 cm) in front of the robot, and 24 checkers (Ø3.6 x 0.7 cm
discs, red on the robot's side, black on the far side), 12 a side on the dark squares of the three rows nearest
each edge. Each episode, 1 to 3 of them (chosen at random) lie off the board, in a row 4.5 cm apart on the table
to its right. Variations: 3, the number of checkers to restore (1, 2 or 3). Success: every starting square holds a
checker of its colour in a 2 x 2 x 1 cm region on it, and nothing is grasped.

The expert, for each checker off the board from the one nearest the robot: comes 9 cm above it, goes down and
grasps it, lifts it, carries it over the first emptied square in board order, lowers it onto the board and lets
go, and rises again.
Differences from RLBench: only three checkers are simulated bodies (the ones to restore, and the rest of the
three on their squares, chosen at random each episode); the other 21 are drawn-only fixtures on their squares,
which cannot be knocked away (24 free discs would cost MJX far more contact pairs). The discs are drawn as
cylinders and collide as inscribed square boxes, with each other, the board, the table and the gripper. RLBench
picks the displaced checkers' positions on the table at random; here they lie in one row beside the board.
RLBench asks each checker back onto its own square, though two of one colour look alike; here either may take
either square.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim.collision_groups import collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks.base import Task, action, place_body, set_free_pose
from mjx_instruct.tasks.registry import register

BOARD_CENTER = np.array([0.2, 0.03])
BOARD_HALF, BOARD_HALF_Z = 0.21, 0.011
SQUARE = 0.048
CHECKER_RADIUS, CHECKER_HALF_Z = 0.018, 0.0035
COLLIDER_HALF = 0.0127                      # the square inscribed in the disc
# Starting squares: the dark squares ((row + column) even) of rows 0-2 (near the robot, red) and 5-7 (black).
HOME_SQUARES = np.array([(r, c) for r in (0, 1, 2, 5, 6, 7) for c in range(8) if (r + c) % 2 == 0])
HOMES = np.stack([BOARD_CENTER[0] + (HOME_SQUARES[:, 0] - 3.5) * SQUARE,
                  BOARD_CENTER[1] + (HOME_SQUARES[:, 1] - 3.5) * SQUARE,
                  np.full(len(HOME_SQUARES), TABLE_Z + 2 * BOARD_HALF_Z + CHECKER_HALF_Z)], axis=1)
MOVABLE = 3                                 # simulated checkers; variation + 1 of them start off the board
STEPS_PER_CHECKER = 6
OFF_BOARD_Y = BOARD_CENTER[1] - BOARD_HALF - 0.045
OFF_BOARD_SPACING = 0.045
RED, BLACK = (0.8, 0.1, 0.1), (0.1, 0.1, 0.1)
PREGRASP = 0.09
GRASP_ABOVE = 0.0085                        # TCP above the checker's centre: fingertips stay clear of the surface
RELEASE_GAP = 0.002                         # the lowered checker's bottom above the board when let go
LIFT = 0.1
REGION_HALF = np.array([0.01, 0.01, 0.005])


def _board_xml() -> str:
  vis = collision_attrs("visual")
  squares = "".join(
      f'<geom type="box" size="{SQUARE / 2} {SQUARE / 2} 0.0005" pos="{(r - 3.5) * SQUARE} {(c - 3.5) * SQUARE} '
      f'{2 * BOARD_HALF_Z + 0.0005}" rgba="0.2 0.45 0.25 1" {vis}/>'
      for r in range(8) for c in range(8) if (r + c) % 2 == 0)
  return (f'<body name="board" pos="{BOARD_CENTER[0]} {BOARD_CENTER[1]} {TABLE_Z}">'
          f'<geom type="box" size="{BOARD_HALF} {BOARD_HALF} {BOARD_HALF_Z}" pos="0 0 {BOARD_HALF_Z}" '
          f'rgba="0.9 0.82 0.65 1" {collision_attrs("world")}/>{squares}</body>')


def _disc_xml(name: str) -> str:
  return (f'<geom name="{name}_disc" type="cylinder" size="{CHECKER_RADIUS} {CHECKER_HALF_Z}" rgba="1 1 1 1" '
          f'{collision_attrs("visual")}/>')


def _checker_xml(name: str) -> str:
  return (f'<body name="{name}" pos="0 0 {TABLE_Z + CHECKER_HALF_Z}"><freejoint name="{name}"/>'
          f'<geom type="box" size="{COLLIDER_HALF} {COLLIDER_HALF} {CHECKER_HALF_Z}" mass="0.01" rgba="0 0 0 0" '
          f'group="3" friction="1 0.01 0.001" {collision_attrs("object")}/>{_disc_xml(name)}'
          f'<site name="{name}_grasp" size="0.004" rgba="0 0 0 0" group="4"/></body>')


def _static_checker_xml(name: str) -> str:
  return f'<body name="{name}" pos="0 0 {TABLE_Z - 0.1}">{_disc_xml(name)}</body>'


@struct.dataclass
class CheckersState:
  start: jax.Array  # (MOVABLE, 3) the simulated checkers' centres at reset
  home: jax.Array   # (MOVABLE, 3) their starting squares' centres
  red: jax.Array    # (MOVABLE,) bool: the checker (and its square) is red, else black
  count: jax.Array  # () int32 how many of them start off the board


def plan(start, home, count, max_steps):
  """The expert's actions: pick up each of the first `count` checkers at `start` and set it down at `home`."""
  rows = []
  for k in range(MOVABLE):
    grasp, place = start[k] + jnp.array([0.0, 0.0, GRASP_ABOVE]), home[k] + jnp.array(
        [0.0, 0.0, GRASP_ABOVE + RELEASE_GAP])
    rows += [action(grasp.at[2].add(PREGRASP), 1.0), action(grasp, 0.0), action(grasp.at[2].add(LIFT), 0.0),
             action(place.at[2].add(LIFT), 0.0), action(place, 1.0), action(place.at[2].add(LIFT), 1.0)]
  rows = jnp.stack(rows)
  # After the last checker the hand stays where it rose to; with none to move it hovers over the board.
  idle = jnp.where(count > 0, rows[STEPS_PER_CHECKER * count - 1],
                   action(jnp.array([*BOARD_CENTER, TABLE_Z + 0.2]), 1.0))
  moving = jnp.arange(max_steps) < STEPS_PER_CHECKER * count
  padded = jnp.concatenate([rows, jnp.broadcast_to(rows[-1], (max_steps - len(rows), rows.shape[1]))])
  return jnp.where(moving[:, None], padded, idle)


@register
class SetupCheckers(Task):
  name = "setup_checkers"
  variation_count = 3
  max_steps = MOVABLE * STEPS_PER_CHECKER

  def objects(self):
    checkers = "".join(_checker_xml(f"checker{k}") for k in range(MOVABLE))
    fixtures = "".join(_static_checker_xml(f"static_checker{j}") for j in range(len(HOMES) - MOVABLE))
    return SceneObjects(worldbody=_board_xml() + checkers + fixtures,
                        graspables=tuple(Graspable(f"checker{k}", f"checker{k}_grasp") for k in range(MOVABLE)))

  def setup(self, scene):
    super().setup(scene)
    self._checkers = jnp.array([scene.body_id(f"checker{k}") for k in range(MOVABLE)])
    self._checker_qpos = [scene.joint_qpos(f"checker{k}") for k in range(MOVABLE)]
    self._static = [scene.body_id(f"static_checker{j}") for j in range(len(HOMES) - MOVABLE)]
    self._discs = jnp.array([scene.geom_id(f"checker{k}_disc") for k in range(MOVABLE)]
                            + [scene.geom_id(f"static_checker{j}_disc") for j in range(len(HOMES) - MOVABLE)])

  def instructions(self, variation):
    n = self.check_variation(variation) + 1
    first = ("place the remaining checker in its initial position on the board" if n == 1 else
             f"place the {n} remaining checkers in their initial positions on the board")
    return (first, "prepare the checkers board", "get the chess board ready for a game of checkers",
            "setup the checkers board", "setup checkers", "arrange the checkers ready for a game",
            "get checkers ready")

  def sample(self, rng, variation, init):
    squares = jax.random.permutation(rng, len(HOMES))   # the first MOVABLE squares' checkers are simulated
    count = (variation + 1).astype(jnp.int32)
    # The checkers in the off-board row, from the one nearest the robot, go to the emptied squares in
    # board order (row, then column): a pairing the scene shows, where a random one would ask a policy
    # to average over the squares.
    board_order = jnp.asarray(HOME_SQUARES[:, 0] * 8 + HOME_SQUARES[:, 1])[squares[:MOVABLE]]
    off_first = jnp.argsort(jnp.where(jnp.arange(MOVABLE) < count, board_order, 100 + jnp.arange(MOVABLE)))
    squares = squares.at[:MOVABLE].set(squares[:MOVABLE][off_first])
    homes = jnp.asarray(HOMES)[squares]
    off_board = jnp.stack([BOARD_CENTER[0] + (jnp.arange(MOVABLE) - 1) * OFF_BOARD_SPACING,
                           jnp.full(MOVABLE, OFF_BOARD_Y), jnp.full(MOVABLE, TABLE_Z + CHECKER_HALF_Z)], axis=1)
    start = jnp.where((jnp.arange(MOVABLE) < count)[:, None], off_board, homes[:MOVABLE])
    qpos = init.qpos
    for k in range(MOVABLE):
      qpos = set_free_pose(qpos, self._checker_qpos[k], start[k])
    episode = init
    for j, body in enumerate(self._static):
      episode = place_body(episode, body, homes[MOVABLE + j])
    red = jnp.asarray(HOME_SQUARES[:, 0] < 4)[squares]
    rgba = episode.geom_rgba.at[self._discs, :3].set(jnp.where(red[:, None], jnp.array(RED), jnp.array(BLACK)))
    return episode.replace(qpos=qpos, geom_rgba=rgba,
                           task=CheckersState(start=start, home=homes[:MOVABLE], red=red[:MOVABLE], count=count))

  def evaluate(self, d, episode):
    s = episode.task
    # Every simulated checker's square holds one of its colour: checkers of a colour look alike, so
    # which of them fills which square is no part of the instruction. Regions are disjoint, so the
    # three squares need three different checkers.
    in_region = jnp.all(jnp.abs(d.xpos[self._checkers][:, None] - s.home[None]) <= jnp.asarray(REGION_HALF), axis=-1)
    same_colour = s.red[:, None] == s.red[None]
    placed = jnp.all(jnp.any(in_region & same_colour, axis=0))
    return placed & (self.attached_body(d) < 0), episode

  def expert(self, episode):
    s = episode.task
    return plan(s.start, s.home, s.count, self.max_steps)
