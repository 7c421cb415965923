import numpy as np

from task_harness import task_tests


def wrong_plan(env, state):
  """Grasp the seat but stop lifting it at 45 degrees."""
  return env.task.lift_plan(state.info["episode"], np.radians([25.0, 45.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("toilet_seat_up", wrong_plan)
