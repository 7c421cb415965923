import numpy as np

from mjx_instruct.tasks.base import pad_plan
from mjx_instruct.tasks.suite import reach_and_drag
from task_harness import outcome, rollout_test, task_tests


def without_stick_plan(env, state):
  """The expert's moves with the gripper left open: the stick stays where it leans."""
  episode = state.info["episode"]
  return pad_plan(reach_and_drag.drag_actions(episode.task, grasp=1.0), env.max_steps)


def drag_one_step_short_plan(env, state):
  """Stop one step short of the end of the drag: the cube is left 8 cm short of the target."""
  actions = state.info["expert_actions"]
  return actions.at[-1].set(actions[-2])


test_expert, test_wrong_behaviour, test_instructions = task_tests("reach_and_drag", without_stick_plan,
                                                                  drag_one_step_short_plan)


@rollout_test("reach_and_drag")
def test_stick_stays_in_the_hand_and_the_cube_slides_upright():
  """The stick is still held at the end; the cube has slid over 20 cm, upright in at least 95% of episodes."""
  env, start, final = outcome("reach_and_drag")
  assert np.all(np.asarray(final.info["gripper"].attached) == 0)
  quat = np.asarray(final.data.xquat[:, env.scene.body_id("cube")])
  up_z = 1 - 2 * (quat[:, 1] ** 2 + quat[:, 2] ** 2)
  assert np.mean(up_z > np.cos(np.radians(10))) >= 0.95
  cube = env.scene.body_id("cube")
  moved = np.linalg.norm(np.asarray(final.data.xpos[:, cube] - start.data.xpos[:, cube]), axis=-1)
  assert np.median(moved) > 0.2
