import numpy as np

from task_harness import task_tests


def wrong_plan(env, state):
  """Grasp the lever but stop pulling with the door still 15 degrees open."""
  return env.task.pull_to(state.info["episode"], np.radians(15.0))


test_expert, test_wrong_behaviour, test_instructions = task_tests("close_door", wrong_plan)
