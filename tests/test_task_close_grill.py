import numpy as np

from task_harness import task_tests


def wrong_plan(env, state):
  """Grasp the handle but let go with the lid still 25 degrees open: it stays there."""
  return env.task.lower_plan(state.info["episode"], np.radians([45.0, 25.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("close_grill", wrong_plan)
