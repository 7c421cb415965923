import numpy as np
import pytest

from mjx_instruct.tasks.suite import lift_numbered_block as numbered
from task_harness import EPISODES, harness, task_tests


def wrong_plan(env, state):
  """Lift the block with the next number instead."""
  episode = state.info["episode"]
  return env.task.expert(episode.replace(variation=(episode.variation + 1) % len(numbered.NUMBERS)))


test_expert, test_wrong_behaviour, test_instructions = task_tests("lift_numbered_block", wrong_plan)


@pytest.mark.xdist_group("lift_numbered_block")
def test_each_block_shows_its_number_as_pips():
  env = harness("lift_numbered_block")[0]
  m = env.scene.mj_model
  for block, number in zip(numbered.BLOCKS, numbered.NUMBERS):
    body = env.scene.body_id(block)
    drawn_only = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body and m.geom_contype[g] == 0]
    assert len(drawn_only) == number


@pytest.mark.xdist_group("lift_numbered_block")
def test_lifting_too_little_fails():
  """A 10 cm lift holds the right block but misses the region 22.5 cm up."""
  env, start, run = harness("lift_numbered_block")
  actions = np.array(start.info["expert_actions"])
  actions[:, 2:, 2] -= numbered.LIFT - 0.1
  final = run(start, actions)
  assert not np.any(np.asarray(final.info["success"]))
  held = np.asarray(final.info["gripper"].attached)
  np.testing.assert_array_equal(held, np.asarray(start.info["episode"].variation))
  assert held.shape == (EPISODES,)
