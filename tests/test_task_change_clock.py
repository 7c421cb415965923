import functools

import numpy as np
import pytest

from task_harness import check_wrong_behaviour_fails, task_tests


def turned_by(degrees, env, state):
  """Grasp the crank as the expert does but turn it `degrees` clockwise."""
  return env.task.turn_crank(state.info["episode"], np.radians(degrees))


# Stopping half way: the minute hand shows 12.07 or so.
test_expert, test_wrong_behaviour, test_instructions = task_tests("change_clock", functools.partial(turned_by, 45.0))


@pytest.mark.xdist_group("change_clock")
@pytest.mark.parametrize("degrees", [-90.0, 130.0])
def test_turning_the_wrong_way_or_too_far_fails(degrees):
  check_wrong_behaviour_fails("change_clock", functools.partial(turned_by, degrees))
