import jax.numpy as jnp

from task_harness import task_tests


def wrong_plan(env, state):
  """Stop short: let go of the charger with its prong tips 2 cm in front of the socket."""
  plan = env.task.expert(state.info["episode"])
  out = plan[2, :3] - plan[3, :3]
  return plan.at[3:, :3].add(out / jnp.linalg.norm(out) * 0.06)


test_expert, test_wrong_behaviour, test_instructions = task_tests("plug_charger_in_power_supply", wrong_plan)
