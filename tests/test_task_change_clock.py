import functools

import numpy as np

from task_harness import task_tests


def turned_by(degrees, env, state):
  """Grasp the crank as the expert does but turn it `degrees` clockwise."""
  return env.task.turn_crank(state.info["episode"], np.radians(degrees))


# Stopping half way (the minute hand shows 12.07 or so), turning the wrong way, turning too far.
test_expert, test_wrong_behaviour, test_instructions = task_tests(
    "change_clock", *(functools.partial(turned_by, degrees) for degrees in (45.0, -90.0, 130.0)))
