import numpy as np

from mjx_instruct.tasks.suite import turn_tap
from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Turn the other tap."""
  episode = state.info["episode"]
  return env.task.expert(episode.replace(variation=1 - episode.variation))


test_expert, test_wrong_behaviour, test_instructions = task_tests("turn_tap", wrong_plan)


@plan_for("turn_tap")
def turn_by_60_degrees(env, start):
  actions = np.array(start.info["expert_actions"])
  short = turn_tap.START_YAW - np.radians(60.0)
  actions[:, -1, 3:7] = [0.0, np.cos(short / 2), np.sin(short / 2), 0.0]
  return actions


@rollout_test("turn_tap")
def test_handle_follows_the_hand_and_a_short_turn_fails():
  env, start, final = outcome("turn_tap", turn_by_60_degrees)
  variation = np.asarray(start.info["episode"].variation)
  hinges = np.array([env.scene.joint_qpos(f"{s}_tap") for s in turn_tap.SIDES])
  turned = np.asarray(final.data.qpos)[np.arange(len(variation)), hinges[variation]]
  np.testing.assert_allclose(turned, -np.radians(60.0), atol=0.1)   # clockwise, as far as the hand turned
  assert not np.any(np.asarray(final.info["success"]))
