import numpy as np
import pytest

from task_harness import check_wrong_behaviour_fails, task_tests

from mjx_instruct.tasks.suite import open_door


def wrong_plan(env, state):
  """Grasp the lever but push the door round without pressing the lever down: the bolt keeps it locked."""
  return env.task.handle_plan(state.info["episode"], 0.0, open_door.ARC)


def stop_short_plan(env, state):
  """Press the lever down but stop pushing with the door 20 degrees open."""
  return env.task.handle_plan(state.info["episode"], open_door.LEVER_RANGE, np.radians([10.0, 20.0]))


test_expert, test_wrong_behaviour, test_instructions = task_tests("open_door", wrong_plan)


@pytest.mark.xdist_group("open_door")
def test_stopping_short_fails():
  check_wrong_behaviour_fails("open_door", stop_short_plan)
