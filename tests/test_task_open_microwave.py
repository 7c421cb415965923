import numpy as np

from task_harness import task_tests


def wrong_plan(env, state):
  """Grasp the handle but stop pulling with the door half open (50 degrees)."""
  return env.task.pull_plan(state.info["episode"], np.radians([25.0, 50.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("open_microwave", wrong_plan)
