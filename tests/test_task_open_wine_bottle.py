import jax
import numpy as np

from mjx_instruct.tasks.base import action
from mjx_instruct.tasks.suite import open_wine_bottle
from task_harness import outcome, plan_for, rollout_test, task_tests


def pulled_without_twisting(env, state):
  """Grasp the cap and lift it straight up, without unscrewing it."""
  actions = env.task.expert(state.info["episode"])
  return actions.at[2].set(actions[1]).at[3, 3:7].set(actions[1, 3:7])


def twisted_a_quarter_turn(env, state):
  """Turn the cap 90 degrees (short of the 150 that unscrew it), then lift it."""
  actions = env.task.expert(state.info["episode"])
  turned = action(actions[1, :3], 0.0, open_wine_bottle.GRASP_YAW - np.pi / 2)
  return actions.at[2:, 3:7].set(turned[3:7])


test_expert, test_wrong_behaviour, test_instructions = task_tests("open_wine_bottle", pulled_without_twisting,
                                                                  twisted_a_quarter_turn)


@plan_for("open_wine_bottle")
def pulled_straight(env, start):
  return jax.vmap(lambda state: pulled_without_twisting(env, state))(start)


@rollout_test("open_wine_bottle")
def test_screwed_cap_stays_on_the_mouth_when_pulled():
  env, start, final = outcome("open_wine_bottle", pulled_straight)
  lift = np.asarray(final.data.qpos[:, env.scene.joint_qpos("cap_lift")])
  # The retainer holds the cap's foot: the hand cannot lift the cap by more than the foot's gap.
  assert np.all(lift < 0.005)
  assert np.all(np.asarray(final.info["gripper"].attached) == 0)


@rollout_test("open_wine_bottle")
def test_unscrewed_cap_comes_off_with_the_hand():
  env, start, final = outcome("open_wine_bottle")
  lift = np.asarray(final.data.qpos[:, env.scene.joint_qpos("cap_lift")])
  assert np.all(np.abs(lift - open_wine_bottle.LIFT) < 0.01)
  assert np.all(np.abs(final.data.qpos[:, env.scene.joint_qpos("cap_turn")]) >= open_wine_bottle.UNSCREW_TURN)
