import numpy as np

from mjx_instruct.tasks.suite import light_bulb_in
from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Screw in the bulb from the other holder."""
  episode = state.info["episode"]
  s = episode.task
  return env.task.expert(episode.replace(task=s.replace(target=1 - s.target)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("light_bulb_in", wrong_plan)


@plan_for("light_bulb_in")
def bulb_turned_anticlockwise(env, start):
  actions = np.array(start.info["expert_actions"])
  anticlockwise = light_bulb_in.PLACE_YAW + light_bulb_in.TWIST
  actions[:, -1, 3:7] = [0.0, np.cos(anticlockwise / 2), np.sin(anticlockwise / 2), 0.0]
  return actions


@rollout_test("light_bulb_in")
def test_seated_bulb_turned_anticlockwise_is_not_screwed_in():
  env, start, final = outcome("light_bulb_in", bulb_turned_anticlockwise)
  # The last step turns the top-down hand by the expert's angle the other way round.
  s = start.info["episode"].task
  bulbs = np.asarray(final.data.xpos[:, [env.scene.body_id(f"bulb{k}") for k in range(2)]])
  seated = np.abs(bulbs[np.arange(len(s.target)), np.asarray(s.target)] - np.asarray(s.socket)).max(-1) < 0.01
  assert seated.mean() >= 0.95
  assert not np.any(np.asarray(final.info["success"]))
