import numpy as np

from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Lower the handset into the slot but keep holding it (the task wants nothing grasped)."""
  return env.task.expert(state.info["episode"]).at[:, 7].min(0.0).at[0, 7].set(1.0)


test_expert, test_wrong_behaviour, test_instructions = task_tests("phone_on_base", wrong_plan)


@plan_for("phone_on_base")
def handset_dropped_on_a_rail(env, start):
  actions = np.array(start.info["expert_actions"])
  yaw = np.asarray(start.info["episode"].task.yaw)
  side = np.stack([-np.sin(yaw), np.cos(yaw)], axis=-1)
  actions[:, 3:, :2] += 0.055 * side[:, None]
  actions[:, 3:, 2] += 0.035
  return actions


@rollout_test("phone_on_base")
def test_handset_dropped_on_a_rail_fails():
  """Released over a rail, 5.5 cm beside the slot, the handset lands on top of the base: no success."""
  env, start, final = outcome("phone_on_base", handset_dropped_on_a_rail)
  assert not np.any(np.asarray(final.info["success"]))
  phone = env.scene.body_id("phone")
  assert np.all(np.asarray(final.data.xpos[:, phone, 2] - start.info["episode"].task.seat[:, 2]) > 0.02)
