import numpy as np

from task_harness import task_tests


def wrong_plan(env, state):
  """Grasp the lid but stop lifting it at 60 degrees."""
  return env.task.lift_plan(state.info["episode"], np.radians([30.0, 60.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("open_box", wrong_plan)
