import numpy as np

from mjx_instruct.tasks.suite import unplug_charger
from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Stop short: pull the charger only 5 cm out of the socket."""
  plan = env.task.expert(state.info["episode"])
  return plan.at[2:, :3].set(plan[1, :3] + (plan[2, :3] - plan[1, :3]) * (0.05 / unplug_charger.PULL))


test_expert, test_wrong_behaviour, test_instructions = task_tests("unplug_charger", wrong_plan)


@plan_for("unplug_charger")
def gripper_kept_open(env, start):
  actions = np.array(start.info["expert_actions"])
  actions[..., 7] = 1.0
  return actions


@rollout_test("unplug_charger")
def test_charger_stays_in_the_socket_when_not_gripped():
  """Going through the motions with the gripper open leaves the charger plugged in."""
  env, start, final = outcome("unplug_charger", gripper_kept_open)
  charger = env.scene.body_id("charger")
  moved = np.linalg.norm(np.asarray(final.data.xpos[:, charger] - start.data.xpos[:, charger]), axis=-1)
  assert np.max(moved) < 0.002
  assert not np.any(np.asarray(final.info["success"]))
