import numpy as np

from mjx_instruct.tasks.base import pad_plan
from mjx_instruct.tasks.suite import open_box, take_shoes_out_of_box as shoes
from task_harness import outcome, rollout_test, task_tests


def one_shoe(env, state):
  """Open the lid but take only the first shoe out."""
  episode = state.info["episode"]
  return pad_plan(env.task.lid_steps(episode) + env.task.shoe_steps(episode, 1), env.max_steps)


def lid_left_shut(env, state):
  """Reach for the shoes without opening the lid: the shut lid keeps the hand out."""
  episode = state.info["episode"]
  return pad_plan(env.task.shoe_steps(episode, len(shoes.SHOES)), env.max_steps)


test_expert, test_wrong_behaviour, test_instructions = task_tests("take_shoes_out_of_box", one_shoe, lid_left_shut)


@rollout_test("take_shoes_out_of_box")
def test_expert_throws_the_lid_back_and_sets_the_shoes_down_upright():
  env, start, final = outcome("take_shoes_out_of_box")
  lid = np.asarray(final.data.qpos[:, env.scene.joint_qpos("box_lid")])
  np.testing.assert_allclose(lid, open_box.RANGE, atol=np.radians(5))
  for name in shoes.SHOES:
    quat = np.asarray(final.data.xquat[:, env.scene.body_id(name)])
    assert np.all(1 - 2 * (quat[:, 1] ** 2 + quat[:, 2] ** 2) > np.cos(np.radians(5)))
