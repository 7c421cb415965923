"""Contact filtering bits (MuJoCo contype/conaffinity).

MJX-JAX reserves contact slots for every candidate geom pair, so we only let pairs that
matter collide: arm links never collide, the gripper touches objects, articulated parts
and the static world; objects touch everything; articulated parts (drawers, button plates)
do not touch the static frame they slide in (their joint limits do that job).
Two geoms collide when (contype1 & conaffinity2) or (contype2 & conaffinity1).
"""

WORLD = 1        # table, floor, static task fixtures
GRIPPER = 2      # palm and finger pads
OBJECT = 4       # free objects
ARTICULATED = 8  # moving parts of fixtures: drawers, doors, button plates
# A task's own pair: a geom with contype TASK_PAIR touches those with conaffinity TASK_PAIR and
# nothing else (a hook on its peg, a blade in its slot, dirt under the broom). A scene holds one
# task, so every task may use it for its own purpose.
TASK_PAIR = 16

CONAFFINITY = {
    "visual": 0,
    "world": GRIPPER | OBJECT,
    "gripper": WORLD | OBJECT | ARTICULATED,
    "object": WORLD | GRIPPER | OBJECT | ARTICULATED,
    "articulated": GRIPPER | OBJECT,
}
CONTYPE = {"visual": 0, "world": WORLD, "gripper": GRIPPER, "object": OBJECT, "articulated": ARTICULATED}


def collision_attrs(kind: str) -> str:
  """MJCF attributes for a geom of the given kind ('visual', 'world', 'gripper', 'object', 'articulated')."""
  if kind not in CONTYPE:
    raise ValueError(f"unknown collision kind {kind!r}; use one of {sorted(CONTYPE)}")
  return f'contype="{CONTYPE[kind]}" conaffinity="{CONAFFINITY[kind]}"'
