"""close_drawer: push the bottom, middle or top drawer of a chest shut (RLBench `close_drawer`).

The chest of `open_drawer` (same frame, drawers, handles, placement and yaw of +-22.5 degrees);
the chosen drawer starts 10 cm open, the others closed. Variations: 3 (bottom, middle, top).
The expert pushes with a closed hand, as RLBench's does: it stops 5 cm in front of the open
drawer's handle, fingers closed, pitched 45 degrees down as in `open_drawer` (a level approach
this close to the base is outside the Panda's workspace), then pushes horizontally until the
drawer is about 1 cm from shut (RLBench pushes 14 cm straight on; stopping short of the stop
keeps the hand from ramming the closed drawer). Nothing is grasped: a closed hand attaches
nothing. Success: the chosen drawer moved in more than 6 cm (less than 4 cm still open).
"""

import jax.numpy as jnp

from mjx_instruct.tasks import fixtures
from mjx_instruct.tasks.base import Task, action, pad_plan
from mjx_instruct.tasks.registry import register
from mjx_instruct.tasks.suite import open_drawer

START_OPEN = 0.10   # the chosen drawer's initial opening (m)
CLOSED_BY = 0.06    # success: it moved in this far
PUSH_LEFT = 0.02    # the TCP stops this short of the handle's shut position; the fingertips lead it
STANDOFF = 0.05


@register
class CloseDrawer(open_drawer.OpenDrawer):
  name = "close_drawer"
  variation_count = 3
  max_steps = 5

  def instructions(self, variation):
    p = open_drawer.POSITIONS[self.check_variation(variation)]
    return (f"close {p} drawer", f"shut the {p} drawer", f"slide the {p} drawer shut")

  tuned_instructions = Task.tuned_instructions  # open_drawer's would tell the hand to pull

  def sample(self, rng, variation, init):
    episode = super().sample(rng, variation, init)
    s = episode.task
    qpos = episode.qpos.at[self._slides[variation]].set(START_OPEN)
    # The handle starts pulled out along the opening direction.
    return episode.replace(qpos=qpos, task=s.replace(handle=s.handle + START_OPEN * s.pull_dir))

  def evaluate(self, d, episode):
    return START_OPEN - d.qpos[self._slides[episode.variation]] > CLOSED_BY, episode

  def expert(self, episode):
    s = episode.task
    quat = fixtures.pitched_quat(-s.pull_dir, open_drawer.APPROACH_PITCH)
    shut = s.handle - (START_OPEN - PUSH_LEFT) * s.pull_dir
    # Come in high and from well in front first: a direct path from the start pose sweeps the hand
    # down through the open drawer.
    above = s.handle + 2 * STANDOFF * s.pull_dir + jnp.array([0.0, 0.0, 0.08])
    return pad_plan([action(above, 0.0, quat=quat), action(s.handle + STANDOFF * s.pull_dir, 0.0, quat=quat),
                     action(shut, 0.0, quat=quat)], self.max_steps)
