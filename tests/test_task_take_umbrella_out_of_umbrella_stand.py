import numpy as np
import pytest

from mjx_instruct.tasks.suite import take_umbrella_out_of_umbrella_stand as umbrella
from task_harness import harness, task_tests


def wrong_plan(env, state):
  """Go through the motions with the gripper open: the umbrella stays in the stand."""
  return env.task.expert(state.info["episode"]).at[:, 7].set(1.0)


test_expert, test_wrong_behaviour, test_instructions = task_tests("take_umbrella_out_of_umbrella_stand", wrong_plan)


@pytest.mark.xdist_group("take_umbrella_out_of_umbrella_stand")
def test_a_short_lift_leaves_the_umbrella_in_the_stand():
  env, start, run = harness("take_umbrella_out_of_umbrella_stand")
  actions = np.array(start.info["expert_actions"])
  actions[:, 2:, 2] -= umbrella.LIFT - 0.04
  final = run(start, actions)
  assert not np.any(np.asarray(final.info["success"]))
  tip = env.scene.site_id("umbrella_tip")
  rise = np.asarray(final.data.site_xpos[:, tip, 2] - start.data.site_xpos[:, tip, 2])
  np.testing.assert_allclose(rise, 0.04, atol=0.01)  # held and raised 4 cm, still upright in the stand
