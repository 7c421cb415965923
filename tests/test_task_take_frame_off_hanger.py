import numpy as np

from mjx_instruct.tasks.suite import take_frame_off_hanger as frame_task
from task_harness import outcome, rollout_test, task_tests


def wrong_plan(env, state):
  """Stop short: pull the frame out only 4 cm, so its hook is still on the peg, then lower it and let go."""
  plan = env.task.expert(state.info["episode"])
  short = (plan[2, :3] - plan[1, :3]) * (0.04 / frame_task.PULL)
  return plan.at[2:, :3].add(short - (plan[2, :3] - plan[1, :3]))


def kept_in_hand(env, state):
  """The whole motion, but the gripper never opens at the end: the frame is still held over the table."""
  return env.task.expert(state.info["episode"]).at[3:, 7].set(0.0)


test_expert, test_wrong_behaviour, test_instructions = task_tests("take_frame_off_hanger", wrong_plan, kept_in_hand)


@rollout_test("take_frame_off_hanger")
def test_frame_lands_upright_on_its_kickstand():
  """Let go 1 cm above the table, the frame stands on its bottom edge and kickstand foot, upright."""
  env, start, final = outcome("take_frame_off_hanger")
  frame = env.scene.body_id("frame")
  w, x, y, z = np.asarray(final.data.xquat[:, frame]).T
  up_z = 1 - 2 * (x**2 + y**2)   # world z component of the frame's up axis
  assert np.all(up_z > np.cos(np.radians(5)))
  np.testing.assert_allclose(np.asarray(final.data.xpos[:, frame, 2]), frame_task.TABLE_Z, atol=3e-3)
