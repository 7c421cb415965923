import numpy as np

from mjx_instruct.tasks.suite import take_usb_out_of_computer as usb
from task_harness import outcome, plan_for, rollout_test, task_tests


def wrong_plan(env, state):
  """Stop short: pull the stick only 1 cm, then let go; its plug stays in the port."""
  plan = env.task.expert(state.info["episode"])
  return plan.at[2:, :3].set(plan[1, :3] + (plan[2, :3] - plan[1, :3]) * (0.01 / usb.PULL))


test_expert, test_wrong_behaviour, test_instructions = task_tests("take_usb_out_of_computer", wrong_plan)


@plan_for("take_usb_out_of_computer")
def gripper_kept_open(env, start):
  actions = np.array(start.info["expert_actions"])
  actions[..., 7] = 1.0
  return actions


@rollout_test("take_usb_out_of_computer")
def test_stick_stays_plugged_until_pulled():
  """With the gripper left open the stick stays in the port, tip within 2 mm of its plugged position."""
  env, start, final = outcome("take_usb_out_of_computer", gripper_kept_open)
  tip = env.scene.site_id("usb_tip")
  moved = np.linalg.norm(np.asarray(final.data.site_xpos[:, tip] - start.data.site_xpos[:, tip]), axis=-1)
  assert np.max(moved) < 0.002
  assert not np.any(np.asarray(final.info["success"]))
