import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim import transforms
from mjx_instruct.tasks.suite import water_plants
from task_harness import outcome, rollout_test, task_tests


def pour_beside_plan(env, state):
  """Tip the can with its spout 15 cm to the side of the pot: the water would land on the table."""
  return jnp.stack(water_plants.water_actions(state.info["episode"].task, aside=0.15))


def upright_over_pot_plan(env, state):
  """Hold the spout tip over the pot, in the pour point, without tipping the can: no water runs out."""
  return jnp.stack(water_plants.water_actions(state.info["episode"].task, tilt=0.0))


def no_grasp_plan(env, state):
  """Make the pouring motion with the hand open: the can stays on the table."""
  return jnp.stack(water_plants.water_actions(state.info["episode"].task, grasp=1.0))


test_expert, test_wrong_behaviour, test_instructions = task_tests(
    "water_plants", pour_beside_plan, upright_over_pot_plan, no_grasp_plan)


@rollout_test("water_plants")
def test_can_turns_with_the_hand_and_its_spout_reaches_the_pour_point():
  """The welded can follows the hand: at the end it is tipped by the expert's 55 degrees (within 3 degrees) and
  its spout tip is within 2 cm of the pour point's centre."""
  env, start, final = outcome("water_plants")
  d, s = final.data, final.info["episode"].task
  forward = np.asarray(transforms.quat_rotate(d.xquat[:, env.scene.body_id("waterer")], jnp.array([1.0, 0.0, 0.0])))
  np.testing.assert_allclose(np.degrees(np.arcsin(-forward[:, 2])), np.degrees(water_plants.TILT), atol=3.0)
  pour_point = jnp.asarray(water_plants.POUR_CENTER + [water_plants.POT_AHEAD, 0.0, 0.0], jnp.float32)
  local = np.asarray(transforms.quat_rotate(transforms.yaw_quat(-s.yaw),
                                            d.site_xpos[:, env.scene.site_id("head")] - s.origin)) - pour_point
  assert np.all(np.linalg.norm(local, axis=-1) < 0.02)
