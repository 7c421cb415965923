import jax.numpy as jnp
import numpy as np

from mjx_instruct.tasks.base import action, pad_plan
from mjx_instruct.tasks.suite import tv_on
from task_harness import outcome, rollout_test, task_tests


def press_in_place(env, state, button):
  """Press `button` (index into tv_on.BUTTONS) on the remote where it lies, without pointing it at the TV."""
  s = state.info["episode"].task
  press = env.task.expert(state.info["episode"])[-1]
  target = s.remote + tv_on.BUTTON_ALONG[button] * jnp.stack([jnp.cos(s.yaw), jnp.sin(s.yaw), 0.0])
  target = target.at[2].set(press[2])
  return pad_plan([action(target + jnp.array([0.0, 0.0, 0.06]), 0.0, s.yaw), action(target, 0.0, s.yaw)],
                  env.task.max_steps)


def wrong_plan(env, state):
  return press_in_place(env, state, tv_on.BUTTONS.index("power"))


test_expert, test_wrong_behaviour, test_instructions = task_tests("tv_on", wrong_plan)


@rollout_test("tv_on")
def test_pressing_in_place_moves_the_button():
  """The wrong plan does press the power button: it fails only because the remote does not point at the TV."""
  env, start, final = outcome("tv_on", wrong_plan)
  power = env.scene.joint_qpos("remote_power")
  assert np.mean(np.asarray(final.data.qpos[:, power]) < -tv_on.PRESS_DEPTH) >= 0.95
  assert not np.any(np.asarray(final.info["success"]))
