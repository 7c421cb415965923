import numpy as np

from mjx_instruct.tasks.base import pad_plan
from mjx_instruct.tasks.suite import slide_cabinet_open_and_place_cups as cabinet
from task_harness import outcome, rollout_test, task_tests


def other_side(env, state):
  """Open the other door and put the cup away in the other half."""
  episode = state.info["episode"]
  other = 1 - episode.variation
  return pad_plan(env.task.open_plan(episode, other) + env.task.place_plan(episode, other), env.max_steps)


def door_only(env, state):
  """Slide the chosen door open but leave the cup on the table."""
  episode = state.info["episode"]
  return pad_plan(env.task.open_plan(episode, episode.variation), env.max_steps)


test_expert, test_wrong_behaviour, test_instructions = task_tests("slide_cabinet_open_and_place_cups", other_side,
                                                                  door_only)


@rollout_test("slide_cabinet_open_and_place_cups")
def test_expert_slides_only_the_chosen_door_and_leaves_the_cup_upright():
  env, start, final = outcome("slide_cabinet_open_and_place_cups")
  variation = np.asarray(start.info["episode"].variation)
  slides = np.stack([np.asarray(final.data.qpos[:, env.scene.joint_qpos(f"{s}_joint")]) for s in cabinet.SIDES], 1)
  rows = np.arange(len(variation))
  np.testing.assert_allclose(slides[rows, variation], cabinet.SLIDE, atol=0.01)
  np.testing.assert_allclose(slides[rows, 1 - variation], 0.0, atol=0.005)
  quat = np.asarray(final.data.xquat[:, env.scene.body_id("cup")])
  assert np.all(1 - 2 * (quat[:, 1] ** 2 + quat[:, 2] ** 2) > np.cos(np.radians(5)))
