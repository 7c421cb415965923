import numpy as np

from mjx_instruct.tasks.suite import take_umbrella_out_of_umbrella_stand as umbrella
from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Go through the motions with the gripper open: the umbrella stays in the stand."""
  return env.task.expert(state.info["episode"]).at[:, 7].set(1.0)


test_expert, test_wrong_behaviour, test_instructions = task_tests("take_umbrella_out_of_umbrella_stand", wrong_plan)


@plan_for("take_umbrella_out_of_umbrella_stand")
def lift_by_4cm(env, start):
  actions = np.array(start.info["expert_actions"])
  actions[:, 2:, 2] -= umbrella.LIFT - 0.04
  return actions


@rollout_test("take_umbrella_out_of_umbrella_stand")
def test_a_short_lift_leaves_the_umbrella_in_the_stand():
  env, start, final = outcome("take_umbrella_out_of_umbrella_stand", lift_by_4cm)
  assert not np.any(np.asarray(final.info["success"]))
  tip = env.scene.site_id("umbrella_tip")
  rise = np.asarray(final.data.site_xpos[:, tip, 2] - start.data.site_xpos[:, tip, 2])
  np.testing.assert_allclose(rise, 0.04, atol=0.01)  # held and raised 4 cm, still upright in the stand
