import numpy as np

from mjx_instruct.tasks.suite import pick_and_lift_small as small
from task_harness import outcome, rollout_test, task_tests


def wrong_plan(env, state):
  """Lift the next shape in the list into the target instead of the named one."""
  episode = state.info["episode"]
  return env.task.expert(episode.replace(variation=(episode.variation + 1) % len(small.SHAPES)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("pick_and_lift_small", wrong_plan)


@rollout_test("pick_and_lift_small")
def test_only_the_named_shape_leaves_the_table():
  env, start, final = outcome("pick_and_lift_small")
  bodies = [env.scene.body_id(b) for b in small.BODIES]
  lift = np.asarray(final.data.xpos[:, bodies, 2] - start.data.xpos[:, bodies, 2])  # (episodes, 5)
  named = np.asarray(start.info["episode"].variation)
  assert np.all(lift[np.arange(len(named)), named] > 0.18)
  others = np.ones_like(lift, bool)
  others[np.arange(len(named)), named] = False
  assert np.all(np.abs(lift[others]) < 0.005)
