import numpy as np

from mjx_instruct.tasks.suite import put_knife_on_chopping_board as knife
from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Lay the knife down on the table beside the board instead of on it."""
  actions = env.task.expert(state.info["episode"])
  return actions.at[3:, 0].set(knife.BOARD_CENTER[0] - knife.BOARD_HALF[0] - 0.08)


test_expert, test_wrong_behaviour, test_instructions = task_tests("put_knife_on_chopping_board", wrong_plan)


@plan_for("put_knife_on_chopping_board")
def knife_kept_in_hand(env, start):
  actions = np.array(start.info["expert_actions"])
  actions[:, 3:, 7] = 0.0
  return actions


@rollout_test("put_knife_on_chopping_board")
def test_holding_the_knife_over_the_board_is_not_enough():
  """Nothing may be grasped at the end: the expert without its final release fails."""
  env, start, final = outcome("put_knife_on_chopping_board", knife_kept_in_hand)
  assert not np.any(np.asarray(final.info["success"]))
  assert np.all(np.asarray(final.info["gripper"].attached) == 0)
  knife_body = env.scene.body_id("knife")
  # The knife is over the board's centre, lying along y: the hand turned it 90 degrees.
  centre = np.asarray(final.data.xpos[:, knife_body, :2])
  np.testing.assert_allclose(centre, np.broadcast_to(knife.BOARD_CENTER, centre.shape), atol=0.01)
  w, x, y, z = np.asarray(final.data.xquat[:, knife_body]).T
  knife_axis_y = 2 * (y * z - w * x)  # world y component of the knife's long (body z) axis
  assert np.all(np.abs(knife_axis_y) > 0.98)
