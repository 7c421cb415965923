import numpy as np

from task_harness import task_tests
from mjx_instruct.tasks.suite import close_laptop_lid


def wrong_plan(env, state):
  """Nudge the lid forward a little, nowhere near upright: it falls back open."""
  return env.task.press_plan(state.info["episode"], close_laptop_lid.PUSH_RADIUS, np.radians([100.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("close_laptop_lid", wrong_plan)
