import jax.numpy as jnp
import numpy as np

from mjx_instruct.sim import transforms
from mjx_instruct.tasks.base import pad_plan
from mjx_instruct.tasks.suite import scoop_with_spatula as scoop
from task_harness import outcome, rollout_test, task_tests


def lift_without_slide_plan(env, state):
  """Grasp, pitch and lift the spatula without sliding it under the cube: the cube stays on the table."""
  return jnp.stack(scoop.scoop_actions(state.info["episode"].task, slide=0.0))


def slide_without_lift_plan(env, state):
  """Stop one step short: the cube is on the blade but still at the table."""
  return pad_plan(scoop.scoop_actions(state.info["episode"].task, lift=False), env.max_steps)


def no_grasp_plan(env, state):
  """Make the scooping motion with the hand open: the spatula stays where it floats."""
  return jnp.stack(scoop.scoop_actions(state.info["episode"].task, grasp=1.0))


test_expert, test_wrong_behaviour, test_instructions = task_tests(
    "scoop_with_spatula", lift_without_slide_plan, slide_without_lift_plan, no_grasp_plan)


@rollout_test("scoop_with_spatula")
def test_cube_rides_flat_on_the_blade():
  """Where the expert succeeds, the cube lies on the blade's top face (its centre 1.1 cm above the blade's centre
  plane, within 2 mm), inside the blade's footprint, upright, and it was carried, not thrown: it moved less than
  6 cm along the table."""
  env, start, final = outcome("scoop_with_spatula")
  success = np.asarray(final.info["success"])
  cube, spatula = env.scene.body_id("cube"), env.scene.body_id("spatula")
  d = final.data
  local = np.asarray(transforms.quat_rotate(transforms.quat_conj(d.xquat[:, spatula]),
                                            d.xpos[:, cube] - d.xpos[:, spatula]))[success]
  np.testing.assert_allclose(local[:, 2], scoop.BLADE_HALF[2] + scoop.CUBE_HALF, atol=0.002)
  assert np.all(np.abs(local[:, :2]) < scoop.BLADE_HALF[:2])
  quat = np.asarray(d.xquat[:, cube])[success]
  assert np.all(1 - 2 * (quat[:, 1] ** 2 + quat[:, 2] ** 2) > np.cos(np.radians(5)))
  moved = np.linalg.norm(np.asarray(d.xpos[:, cube, :2] - start.data.xpos[:, cube, :2]), axis=-1)[success]
  assert np.all(moved < 0.06)
