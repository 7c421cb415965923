"""put_books_on_bookshelf: put the first 1, 2 or 3 books onto the bookshelf's top shelf (RLBench
`put_books_on_bookshelf`).

A static bookshelf (40 cm wide, 18 cm deep: a closed lower compartment under a top shelf 15 cm above the
table, with sides and a back rising 12 cm above it, open at the top and the front) faces the robot at a
random spot with a yaw of +-15 degrees. Three free books (15 x 6 x 2.5 cm boxes, 0.15 kg: book0, book1,
book2) lie flat on the table in front of it, resampled at least 17 cm apart with random yaw. Variations:
how many books (1, 2, 3). Success: the first n books in the order book2, book1, book0 have their centres
in the top shelf's region (the shelf's 36 x 14 cm top, up to 10 cm above it).

The expert takes 6 macro steps per book, book2 first: above the book, grip it top-down across its width,
lift it above the shelf's walls, carry it down in front of the shelf (the hand turned so the book's long side
runs along the shelf) at the height where it is let go, slide it in and let go just above the shelf or the
books already there, move up. The books stack.
Differences from RLBench: RLBench's scene model is not available; this design follows its task definition
(three books, a top-shelf region, the demo ending after the n-th book). The books are smaller than RLBench's
(about 20 x 14 x 3 cm) so they fit the gripper's 8 cm opening, the yaw is +-15 degrees (RLBench: +-90),
and the shelf stands on the table, inside the arm's top-down workspace. The shelf's top board touches free
objects only, so the gripper passes through it; the rest of the shelf is drawn only. The scene keeps the
16 nearest box pairs per substep.
"""

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_instruct.sim import transforms
from mjx_instruct.sim.collision_groups import CONTYPE, collision_attrs
from mjx_instruct.sim.scene import TABLE_Z, Graspable, SceneObjects
from mjx_instruct.tasks import placement
from mjx_instruct.tasks.base import Task, action, pad_plan, place_body, set_free_pose
from mjx_instruct.tasks.hinged import box_geom, facing_pose, mjcf_values, site_xml
from mjx_instruct.tasks.registry import register

BOOKS = ("book0", "book1", "book2")
ORDER = (2, 1, 0)                        # the books to shelve, first to last
BOOK_HALF = np.array([0.075, 0.03, 0.0125])   # long side along the book's x, gripped across its y
BOOK_COLORS = ("0.7 0.15 0.12 1", "0.15 0.35 0.65 1", "0.2 0.5 0.25 1")
SHELF_HALF = np.array([0.09, 0.2])       # top board's half depth (x) and half width (y)
SHELF_TOP = 0.15                         # the top board's upper face above the table
WALL_RISE = 0.12                         # sides and back above the top board
REGION_HALF = (0.07, 0.18)
REGION_HEIGHT = 0.1
SPAWN_LOW, SPAWN_HIGH = (0.34, -0.05), (0.38, 0.05)   # shelf centre
MAX_YAW = np.radians(15.0)
BOOK_LOW, BOOK_HIGH = (0.0, -0.24), (0.14, 0.24)      # book centres, world frame
MIN_BOOK_DISTANCE = 0.17
STACK_X = -0.01                          # where the books are stacked, shelf frame (centre of the top board: 0)
FRONT_X = -0.2                           # in front of the shelf, shelf frame, before sliding a book in
CLEARANCE = 0.012                        # a book's underside above the shelf or the book below it when let go
CARRY_ABOVE = 0.04                       # a lifted book's underside above the shelf's walls
STEPS_PER_BOOK = 6
_OBJECTS_ONLY = f'contype="0" conaffinity="{CONTYPE["object"]}"'


def _shelf_xml() -> str:
  """The bookshelf (body `bookshelf`, origin on the table under its centre, x away from the robot)."""
  dx, dy = SHELF_HALF
  t = 0.008
  wood, dark = "0.5 0.33 0.2 1", "0.4 0.26 0.16 1"
  top_board = (f'<geom name="top_shelf" type="box" size="{mjcf_values((dx, dy, t))}" '
               f'pos="{mjcf_values((0, 0, SHELF_TOP - t))}" rgba="{wood}" {_OBJECTS_ONLY}/>')
  height = SHELF_TOP + WALL_RISE
  drawn = [((dx, dy, (SHELF_TOP - 2 * t) / 2), (0, 0, (SHELF_TOP - 2 * t) / 2), dark),   # lower compartment
           ((t, dy, height / 2), (dx + t, 0, height / 2), wood),                            # back
           ((dx, t, height / 2), (0, dy + t, height / 2), wood), ((dx, t, height / 2), (0, -dy - t, height / 2), wood)]
  return (f'<body name="bookshelf" pos="0.36 0 {TABLE_Z}">{top_board}'
          + "".join(box_geom(h, p, rgba) for h, p, rgba in drawn) + '</body>')


def _book_xml(name: str, rgba: str) -> str:
  return (f'<body name="{name}" pos="0 0 {TABLE_Z + BOOK_HALF[2]}"><freejoint name="{name}"/>'
          f'<geom name="{name}" type="box" size="{mjcf_values(BOOK_HALF)}" mass="0.15" rgba="{rgba}" '
          f'friction="1 0.01 0.001" {collision_attrs("object")}/>'
          + site_xml(f"{name}_grasp", (0.0, 0.0, 0.0)) + '</body>')


@struct.dataclass
class BookState:
  shelf: jax.Array       # (3,) shelf origin on the table
  shelf_yaw: jax.Array   # ()
  books: jax.Array       # (3, 3) book centres at reset, in BOOKS order
  book_yaws: jax.Array   # (3,)


@register
class PutBooksOnBookshelf(Task):
  name = "put_books_on_bookshelf"
  variation_count = len(BOOKS)
  max_steps = STEPS_PER_BOOK * len(BOOKS)

  def objects(self):
    return SceneObjects(worldbody=_shelf_xml() + "".join(_book_xml(b, c) for b, c in zip(BOOKS, BOOK_COLORS)),
                        graspables=tuple(Graspable(b, f"{b}_grasp") for b in BOOKS), max_geom_pairs=16)

  def setup(self, scene):
    super().setup(scene)
    self._qpos = [scene.joint_qpos(b) for b in BOOKS]
    self._bodies = jnp.array([scene.body_id(b) for b in BOOKS])

  def instructions(self, variation):
    n = self.check_variation(variation) + 1
    return (f"put {n} books on bookshelf", f"pick up {n} books and place them on the top shelf",
            f"stack {n} books up on the top shelf")

  def sample(self, rng, variation, init):
    rng_shelf, rng_xy, rng_yaw = jax.random.split(rng, 3)
    shelf, quat, shelf_yaw = facing_pose(rng_shelf, SPAWN_LOW, SPAWN_HIGH, MAX_YAW, TABLE_Z)
    xy = placement.sample_separated(rng_xy, len(BOOKS), BOOK_LOW, BOOK_HIGH, MIN_BOOK_DISTANCE)
    yaws = jax.random.uniform(rng_yaw, (len(BOOKS),), minval=-jnp.pi, maxval=jnp.pi)
    books = jnp.concatenate([xy, jnp.full((len(BOOKS), 1), TABLE_Z + BOOK_HALF[2])], axis=1)
    qpos = init.qpos
    for k, adr in enumerate(self._qpos):
      qpos = set_free_pose(qpos, adr, books[k], transforms.yaw_quat(yaws[k]))
    episode = place_body(init.replace(qpos=qpos), self.scene.body_id("bookshelf"), shelf, quat)
    return episode.replace(task=BookState(shelf=shelf, shelf_yaw=shelf_yaw, books=books, book_yaws=yaws))

  def shelved(self, d, episode):
    """(3,) bool: which books (BOOKS order) have their centres in the top shelf's region."""
    s = episode.task
    local = transforms.to_yaw_frame(s.shelf, s.shelf_yaw, d.xpos[self._bodies])
    return (jnp.all(jnp.abs(local[:, :2]) <= jnp.asarray(REGION_HALF), axis=-1)
            & (local[:, 2] >= SHELF_TOP) & (local[:, 2] <= SHELF_TOP + REGION_HEIGHT))

  def evaluate(self, d, episode):
    needed = jnp.arange(len(BOOKS)) <= episode.variation   # the first n of ORDER
    return jnp.all(self.shelved(d, episode)[jnp.asarray(ORDER)] | ~needed), episode

  def expert(self, episode):
    return self.shelve_plan(episode, jnp.asarray(ORDER), episode.variation + 1)

  def shelve_plan(self, episode, order, count, stack_x: float = STACK_X):
    """Shelve the books `order` (3,) (indices into BOOKS) one after the other, stacking them at `stack_x`
    (shelf frame); the plan stops after `count` (traced int) books, its remaining rows repeating the last
    action."""
    s = episode.task
    up = jnp.array([0.0, 0.0, 1.0])
    rot = transforms.yaw_quat(s.shelf_yaw)
    wall_top = s.shelf[2] + SHELF_TOP + WALL_RISE
    steps = []
    for level, book in enumerate(order):
      centre, yaw = s.books[book], s.book_yaws[book]
      # The fingers close across the book's width (its y): the hand's yaw is the book's, folded into
      # [-pi/2, pi/2] (a box is 2-fold symmetric). Over the shelf they close along its depth, so the book's
      # long side runs along the shelf; of the two such yaws the nearer one is taken.
      grip_yaw = jnp.mod(yaw + jnp.pi / 2, jnp.pi) - jnp.pi / 2
      place_yaw = s.shelf_yaw + jnp.where(grip_yaw >= s.shelf_yaw, jnp.pi / 2, -jnp.pi / 2)
      release_z = s.shelf[2] + SHELF_TOP + (2 * level + 1) * BOOK_HALF[2] + CLEARANCE
      carry_z = wall_top + CARRY_ABOVE + BOOK_HALF[2]
      front = s.shelf + transforms.quat_rotate(rot, jnp.array([FRONT_X, 0.0, 0.0]))
      stack = s.shelf + transforms.quat_rotate(rot, jnp.array([stack_x, 0.0, 0.0]))
      steps += [action(centre + 0.06 * up, 1.0, grip_yaw), action(centre, 0.0, grip_yaw),
                action(centre.at[2].set(carry_z), 0.0, grip_yaw), action(front.at[2].set(release_z), 0.0, place_yaw),
                action(stack.at[2].set(release_z), 1.0, place_yaw), action(stack.at[2].set(carry_z), 1.0, place_yaw)]
    plan = pad_plan(steps, self.max_steps)
    # Rows past the count-th book repeat that book's last action.
    last = STEPS_PER_BOOK * count - 1
    return plan[jnp.minimum(jnp.arange(self.max_steps), last)]
