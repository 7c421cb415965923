import numpy as np

from mjx_instruct.tasks.suite import close_jar
from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Put the lid on the other jar, with the twist."""
  episode = state.info["episode"]
  s = episode.task
  return env.task.expert(episode.replace(task=s.replace(target=1 - s.target)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("close_jar", wrong_plan)


@plan_for("close_jar")
def lid_let_go_untwisted(env, start):
  actions = np.array(start.info["expert_actions"])
  actions[:, -1] = actions[:, -2]   # the seated lid is let go where it was put down
  actions[:, -1, 7] = 1.0
  return actions


@rollout_test("close_jar")
def test_lid_left_on_the_jar_without_twisting_is_not_screwed():
  env, start, final = outcome("close_jar", lid_let_go_untwisted)
  lid = env.scene.body_id("lid")
  jars = np.asarray(start.info["episode"].task.jars)
  target = np.asarray(start.info["episode"].task.target)
  offset = np.asarray(final.data.xpos[:, lid]) - jars[np.arange(len(target)), target]
  on_rim = np.abs(offset[:, 2] - close_jar.JAR_HEIGHT - close_jar.LID_HALF_Z) < 0.005
  assert on_rim.mean() >= 0.95 and np.all(np.abs(offset[:, :2]) < 0.01)
  assert not np.any(np.asarray(final.info["success"]))
