import numpy as np

from mjx_instruct.tasks.suite import pick_up_cup, stack_cups
from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Stack the other two cups into a cup of another colour instead of the named one."""
  episode = state.info["episode"]
  cups = episode.task.cups
  return env.task.expert(episode.replace(task=episode.task.replace(cups=cups[np.array([1, 0, 2])])))


test_expert, test_wrong_behaviour, test_instructions = task_tests("stack_cups", wrong_plan)


@plan_for("stack_cups")
def first_cup_only(env, start):
  actions = np.array(start.info["expert_actions"])
  actions[:, 5:] = actions[:, 4:5]
  return actions


@rollout_test("stack_cups")
def test_one_cup_nested_is_not_enough_and_stays_nested():
  """Stop after the first cup, the one nearer the base cup: it stands on the base cup's floor, upright,
  the other is where it was, and the task is not done."""
  env, start, final = outcome("stack_cups", first_cup_only)
  assert not np.any(np.asarray(final.info["success"]))
  cups = np.asarray(start.info["episode"].task.cups)
  nearer = 1 + np.argmin(np.linalg.norm(cups[:, 1:, :2] - cups[:, :1, :2], axis=-1), axis=1)
  assert len(set(nearer)) == 2  # both cups come first somewhere among these starts
  rows = np.arange(len(cups))
  ids = [env.scene.body_id(c) for c in stack_cups.CUPS]
  bodies = np.asarray(final.data.xpos[:, ids])
  offset = bodies[rows, nearer] - bodies[:, 0]
  assert np.all(np.linalg.norm(offset[:, :2], axis=-1) < 0.005)
  np.testing.assert_allclose(offset[:, 2], pick_up_cup.NEST_STEP, atol=0.002)
  np.testing.assert_allclose(bodies[rows, 3 - nearer, :2], cups[rows, 3 - nearer, :2], atol=0.005)
  quat = np.asarray(final.data.xquat[:, ids])[rows, nearer]
  assert np.all(1 - 2 * (quat[:, 1] ** 2 + quat[:, 2] ** 2) > np.cos(np.radians(3)))
