import numpy as np

from mjx_instruct.tasks.suite import lift_numbered_block as numbered
from task_harness import PLAN_EPISODES, outcome, plan_for, rollout_test, task_env, task_tests


def wrong_plan(env, state):
  """Lift the block with the next number instead."""
  episode = state.info["episode"]
  return env.task.expert(episode.replace(variation=(episode.variation + 1) % len(numbered.NUMBERS)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("lift_numbered_block", wrong_plan)


def test_each_block_shows_its_number_as_pips():
  env = task_env("lift_numbered_block")
  m = env.scene.mj_model
  for block, number in zip(numbered.BLOCKS, numbered.NUMBERS):
    body = env.scene.body_id(block)
    drawn_only = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body and m.geom_contype[g] == 0]
    assert len(drawn_only) == number


@plan_for("lift_numbered_block")
def lift_by_10cm(env, start):
  actions = np.array(start.info["expert_actions"])
  actions[:, 2:, 2] -= numbered.LIFT - 0.1
  return actions


@rollout_test("lift_numbered_block")
def test_lifting_too_little_fails():
  """A 10 cm lift holds the right block but misses the region 22.5 cm up."""
  env, start, final = outcome("lift_numbered_block", lift_by_10cm)
  assert not np.any(np.asarray(final.info["success"]))
  held = np.asarray(final.info["gripper"].attached)
  np.testing.assert_array_equal(held, np.asarray(start.info["episode"].variation))
  assert held.shape == (PLAN_EPISODES,)
