import numpy as np

from mjx_instruct.sim.scene import TABLE_Z
from mjx_instruct.tasks.base import pad_plan
from mjx_instruct.tasks.suite import play_jenga as jenga
from task_harness import outcome, plan_for, rollout_test, task_tests


def stop_short_plan(env, state):
  """Pull the brick only 8 cm, then let go: its inner end is still inside the tower."""
  return pad_plan(jenga.pull_actions(state.info["episode"].task, pull=0.08), env.max_steps)


def still_holding_plan(env, state):
  """Pull the brick all the way out but keep holding it."""
  return pad_plan(jenga.pull_actions(state.info["episode"].task, release=0.0), env.max_steps)


test_expert, test_wrong_behaviour, test_instructions = task_tests("play_jenga", stop_short_plan, still_holding_plan)


@plan_for("play_jenga")
def gripper_kept_open(env, start):
  actions = np.array(start.info["expert_actions"])
  actions[..., 7] = 1.0
  return actions


@rollout_test("play_jenga")
def test_brick_rests_in_the_tower_until_pulled():
  """With the gripper left open the brick stays where it rests on the layer below, within 2 mm."""
  env, start, final = outcome("play_jenga", gripper_kept_open)
  target = env.scene.body_id("target_brick")
  moved = np.linalg.norm(np.asarray(final.data.xpos[:, target] - start.data.xpos[:, target]), axis=-1)
  assert np.max(moved) < 0.002
  assert not np.any(np.asarray(final.info["success"]))


@rollout_test("play_jenga")
def test_pulled_brick_comes_out_along_its_length_and_drops_to_the_table():
  """The expert's brick has moved 15-19 cm along its own axis, hardly sideways, and fallen to the table."""
  env, start, final = outcome("play_jenga")
  target = env.scene.body_id("target_brick")
  yaw = np.asarray(start.info["episode"].task.yaw)
  moved = np.asarray(final.data.xpos[:, target] - start.data.xpos[:, target])
  along = -(moved[:, 0] * np.cos(yaw) + moved[:, 1] * np.sin(yaw))
  sideways = -moved[:, 0] * np.sin(yaw) + moved[:, 1] * np.cos(yaw)
  assert np.all((along > 0.15) & (along < 0.19))
  assert np.all(np.abs(sideways) < 0.01)
  assert np.all(np.asarray(final.data.xpos[:, target, 2]) < TABLE_Z + 0.03)
