from mjx_instruct.tasks.suite import take_usb_out_of_computer as usb
from task_harness import task_tests


def wrong_plan(env, state):
  """Stop short: bring the stick's plug up to the port's mouth without pushing it in."""
  plan = env.task.expert(state.info["episode"])
  return plan.at[3:, 0].add(-2 * usb.PLUG_HALF[0])


test_expert, test_wrong_behaviour, test_instructions = task_tests("insert_usb_in_computer", wrong_plan)

