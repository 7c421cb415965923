import numpy as np

from mjx_instruct.tasks.suite import move_hanger as move_task
from mjx_instruct.tasks.suite import place_hanger_on_rack as hanger_task
from task_harness import outcome, rollout_test, task_tests


def wrong_plan(env, state):
  """The right motions onto the wrong rack: lift the hanger off the right rail and hang it back there."""
  return env.task.expert(state.info["episode"]).at[3:, 1].set(-move_task.RAIL_Y)


def kept_in_hand(env, state):
  """Bring the hook down onto the left rail but never let go."""
  return env.task.expert(state.info["episode"]).at[4:, 7].set(0.0)


test_expert, test_wrong_behaviour, test_instructions = task_tests("move_hanger", wrong_plan, kept_in_hand)


@rollout_test("move_hanger")
def test_hanger_hangs_plumb_from_the_left_rail_where_it_was_along_the_right():
  """The hook rests on the left rail's top at the x it had on the right rail, the hanger upright under it."""
  env, start, final = outcome("move_hanger")
  hanger = env.scene.body_id("hanger")
  w, x, y, z = np.asarray(final.data.xquat[:, hanger]).T
  assert np.all(1 - 2 * (x**2 + y**2) > np.cos(np.radians(3)))
  hook = np.asarray(final.data.site_xpos[:, env.scene.site_id("hanger_hook")])
  start_hook = np.asarray(start.info["episode"].task.contact)
  np.testing.assert_allclose(hook[:, 0], start_hook[:, 0], atol=3e-3)
  np.testing.assert_allclose(hook[:, 1], move_task.RAIL_Y, atol=3e-3)
  np.testing.assert_allclose(hook[:, 2], hanger_task.TABLE_Z + hanger_task.RAIL_TOP, atol=2e-3)
