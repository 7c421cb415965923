import numpy as np

from task_harness import task_tests
from mjx_instruct.tasks.suite import toilet_seat_down


def wrong_plan(env, state):
  """Nudge the seat forward a little, nowhere near upright: it falls back against its stop."""
  return env.task.press_plan(state.info["episode"], toilet_seat_down.PUSH_RADIUS, np.radians([95.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("toilet_seat_down", wrong_plan)
