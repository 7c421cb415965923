import numpy as np

from mjx_instruct.tasks.suite import basketball_in_hoop as hoop
from task_harness import outcome, rollout_test, task_tests


def wrong_plan(env, state):
  """Drop the ball short of the hoop, halfway between the ball's spot and the rim."""
  episode = state.info["episode"]
  s = episode.task
  short = s.rim.at[:2].set(0.5 * (s.ball[:2] + s.rim[:2]))
  return env.task.expert(episode.replace(task=s.replace(rim=short)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("basketball_in_hoop", wrong_plan)


@rollout_test("basketball_in_hoop")
def test_ball_lands_on_the_table_below_the_rim():
  env, start, final = outcome("basketball_in_hoop")
  ball = np.asarray(final.data.xpos[:, env.scene.body_id("ball")])
  rim = np.asarray(start.info["episode"].task.rim)
  assert np.all(np.linalg.norm(ball[:, :2] - rim[:, :2], axis=-1) < 0.02)
  np.testing.assert_allclose(ball[:, 2] - env.scene.mj_model.body_pos[env.scene.body_id("ball")][2], 0.0, atol=0.01)
  assert np.all(np.asarray(final.info["gripper"].attached) == -1)
  # The rim centre stays inside the workspace for every yaw.
  assert np.all((rim[:, 0] >= hoop.WORKSPACE_LOW[0]) & (rim[:, 0] <= hoop.WORKSPACE_HIGH[0]))
