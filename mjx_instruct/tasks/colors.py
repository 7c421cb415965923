"""RLBench's colour tables. Variation i of a colour task uses colour i."""

import numpy as np

COLORS = (
    ("red", (1.0, 0.0, 0.0)), ("maroon", (0.5, 0.0, 0.0)), ("lime", (0.0, 1.0, 0.0)),
    ("green", (0.0, 0.5, 0.0)), ("blue", (0.0, 0.0, 1.0)), ("navy", (0.0, 0.0, 0.5)),
    ("yellow", (1.0, 1.0, 0.0)), ("cyan", (0.0, 1.0, 1.0)), ("magenta", (1.0, 0.0, 1.0)),
    ("silver", (0.75, 0.75, 0.75)), ("gray", (0.5, 0.5, 0.5)), ("orange", (1.0, 0.5, 0.0)),
    ("olive", (0.5, 0.5, 0.0)), ("purple", (0.5, 0.0, 0.5)), ("teal", (0.0, 0.5, 0.5)),
    ("azure", (0.0, 0.5, 1.0)), ("violet", (0.5, 0.0, 1.0)), ("rose", (1.0, 0.0, 0.5)),
    ("black", (0.0, 0.0, 0.0)), ("white", (1.0, 1.0, 1.0)),
)
# The button tasks drop red and lime: their plates show red unpressed and green pressed.
COLORS18 = tuple(c for c in COLORS if c[0] not in ("red", "lime"))

COLOR_NAMES = tuple(name for name, _ in COLORS)
COLOR_RGB = np.array([rgb for _, rgb in COLORS], dtype=np.float32)
COLOR18_NAMES = tuple(name for name, _ in COLORS18)
COLOR18_RGB = np.array([rgb for _, rgb in COLORS18], dtype=np.float32)
