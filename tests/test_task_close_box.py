import numpy as np

from task_harness import task_tests
from mjx_instruct.tasks.suite import close_box


def wrong_plan(env, state):
  """Grasp the lid but bring it only half way down (60 degrees open)."""
  return env.task.lift_plan(state.info["episode"], np.radians([105.0, 60.0]), close_box.PREGRASP)


test_expert, test_wrong_behaviour, test_instructions = task_tests("close_box", wrong_plan)
