import numpy as np

from mjx_instruct.tasks.suite import place_hanger_on_rack as hanger_task
from task_harness import outcome, rollout_test, task_tests


def wrong_plan(env, state):
  """Carry the hanger to 10 cm short of the rail and let go there: it falls to the table."""
  return env.task.expert(state.info["episode"]).at[3:, 0].add(-0.1)


def kept_in_hand(env, state):
  """Bring the hook down onto the rail but never let go."""
  return env.task.expert(state.info["episode"]).at[4:, 7].set(0.0)


test_expert, test_wrong_behaviour, test_instructions = task_tests("place_hanger_on_rack", wrong_plan, kept_in_hand)


@rollout_test("place_hanger_on_rack")
def test_hanger_hangs_plumb_from_the_rail():
  """Let go 3 mm above the rail, the hook comes to rest on the rail's top with the hanger upright under it."""
  env, start, final = outcome("place_hanger_on_rack")
  hanger = env.scene.body_id("hanger")
  w, x, y, z = np.asarray(final.data.xquat[:, hanger]).T
  assert np.all(1 - 2 * (x**2 + y**2) > np.cos(np.radians(3)))
  hook = np.asarray(final.data.site_xpos[:, env.scene.site_id("hanger_hook")])
  np.testing.assert_allclose(hook[:, 0], hanger_task.RACK_X, atol=3e-3)
  np.testing.assert_allclose(hook[:, 2], hanger_task.TABLE_Z + hanger_task.RAIL_TOP, atol=2e-3)
