import numpy as np

from mjx_instruct.tasks.suite import take_frame_off_hanger as frame_task
from task_harness import outcome, rollout_test, task_tests


def wrong_plan(env, state):
  """Stop one step short: let go with the hook still 6 cm in front of the peg, so the frame falls."""
  plan = env.task.expert(state.info["episode"])
  return plan.at[4:].set(plan[3].at[7].set(1.0))


def kept_in_hand(env, state):
  """Slide the hook onto the peg but never let go."""
  return env.task.expert(state.info["episode"]).at[4:, 7].set(0.0)


test_expert, test_wrong_behaviour, test_instructions = task_tests("hang_frame_on_hanger", wrong_plan, kept_in_hand)


@rollout_test("hang_frame_on_hanger")
def test_frame_hangs_plumb_on_the_peg():
  """Let go, the frame drops the 3 mm onto the peg and hangs there upright, its hook on the peg's top."""
  env, start, final = outcome("hang_frame_on_hanger")
  frame = env.scene.body_id("frame")
  w, x, y, z = np.asarray(final.data.xquat[:, frame]).T
  assert np.all(1 - 2 * (x**2 + y**2) > np.cos(np.radians(3)))
  hook = np.asarray(final.data.site_xpos[:, env.scene.site_id("frame_hook"), 2])
  np.testing.assert_allclose(hook, frame_task.TABLE_Z + frame_task.PEG_Z + frame_task.PEG_RADIUS, atol=2e-3)
