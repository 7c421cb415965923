import numpy as np

from mjx_instruct.tasks.suite import take_lid_off_saucepan as saucepan
from task_harness import outcome, rollout_test, task_tests


def wrong_plan(env, state):
  """Stop short: grasp the knob but lift the lid only 6 cm, below the region."""
  plan = env.task.expert(state.info["episode"])
  return plan.at[2:, 2].add(0.06 - saucepan.LIFT)


test_expert, test_wrong_behaviour, test_instructions = task_tests("take_lid_off_saucepan", wrong_plan)


@rollout_test("take_lid_off_saucepan")
def test_lid_rests_on_the_pan_until_lifted():
  """At reset the lid sits still on the rim; the expert carries it up with the hand."""
  env, start, final = outcome("take_lid_off_saucepan")
  knob = env.scene.site_id("lid_knob")
  rest = np.asarray(start.info["episode"].task.knob)
  np.testing.assert_allclose(np.asarray(start.data.site_xpos[:, knob]), rest, atol=2e-3)
  rise = np.asarray(final.data.site_xpos[:, knob, 2]) - rest[:, 2]
  np.testing.assert_allclose(rise, saucepan.LIFT, atol=0.01)
