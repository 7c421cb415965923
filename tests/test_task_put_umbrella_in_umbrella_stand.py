import numpy as np

from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Lower the umbrella into the stand but keep holding it (the task wants nothing grasped)."""
  return env.task.expert(state.info["episode"]).at[1:, 7].set(0.0)


test_expert, test_wrong_behaviour, test_instructions = task_tests("put_umbrella_in_umbrella_stand", wrong_plan)


@plan_for("put_umbrella_in_umbrella_stand")
def umbrella_beside_the_stand(env, start):
  actions = np.array(start.info["expert_actions"])
  stand_x = np.asarray(start.info["episode"].task.stand[:, 0])
  actions[:, 3:, 0] += np.where(stand_x > 0.2, -0.15, 0.15)[:, None]
  return actions


@rollout_test("put_umbrella_in_umbrella_stand")
def test_umbrella_stood_beside_the_stand_fails():
  """The same moves 15 cm beside the stand (towards the workspace's middle) stand the umbrella outside it."""
  env, start, final = outcome("put_umbrella_in_umbrella_stand", umbrella_beside_the_stand)
  assert not np.any(np.asarray(final.info["success"]))
  tip = np.asarray(final.data.site_xpos[:, env.scene.site_id("umbrella_tip")])
  assert np.all(np.linalg.norm(tip[:, :2] - np.asarray(start.info["episode"].task.stand[:, :2]), axis=-1) > 0.1)
