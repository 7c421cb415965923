import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_instruct.models import policy as pol

CONFIG = pol.PolicyConfig(num_cameras=2, context=4, width=32, depth=2, heads=2)
FEATURES = 12


def key(seed):
  # rbg keys compile much faster than threefry on XLA:CPU (see test_models_m3ae.py).
  return jax.random.key(seed, impl="rbg")


@pytest.fixture(scope="module")
def model():
  params = jax.jit(lambda k: pol.init_policy(k, CONFIG, FEATURES))(key(0))
  apply = jax.jit(lambda p, *inputs: pol.InstructRLPolicy(CONFIG).apply({"params": p}, *inputs))
  return params, apply


def _window(batch=2, seed=0):
  rng = np.random.default_rng(seed)
  steps = CONFIG.context
  features = rng.normal(size=(batch, steps, CONFIG.num_cameras, FEATURES)).astype(np.float32)
  proprio = rng.uniform(size=(batch, steps, 4)).astype(np.float32)
  actions = rng.normal(size=(batch, steps, 8)).astype(np.float32)
  actions[..., 3:7] /= np.linalg.norm(actions[..., 3:7], axis=-1, keepdims=True)
  actions[..., 7] = rng.integers(0, 2, size=(batch, steps))
  prev_actions = np.concatenate([np.zeros_like(actions[:, :1]), actions[:, :-1]], axis=1)
  return features, proprio, prev_actions, actions, np.ones((batch, steps), np.float32)


def test_output_layout(model):
  params, apply = model
  features, proprio, prev_actions, _, step_mask = _window()
  out = apply(params, features, proprio, prev_actions, step_mask)
  assert out.shape == (2, 4, 8) and pol.ACTION_LAYOUT[3:7] == ("qw", "qx", "qy", "qz")
  np.testing.assert_allclose(jnp.linalg.norm(out[..., 3:7], axis=-1), 1.0, rtol=1e-5)
  assert bool(jnp.all((out[..., 7] > 0) & (out[..., 7] < 1)))
  assert CONFIG.tokens_per_step == 2 + 5


@pytest.mark.parametrize("part", ["features", "proprio", "prev_actions"])
@pytest.mark.parametrize("step", [1, 2, 3])
def test_future_never_leaks(model, part, step):
  params, apply = model
  inputs = dict(zip(["features", "proprio", "prev_actions"], _window()[:3]))
  step_mask = np.ones((2, 4), np.float32)
  base = apply(params, *inputs.values(), step_mask)
  inputs[part] = inputs[part].copy()
  inputs[part][:, step] += 5.0
  out = apply(params, *inputs.values(), step_mask)
  np.testing.assert_array_equal(out[:, :step], base[:, :step])  # exactly: the mask zeroes the weights
  assert not np.allclose(out[:, step], base[:, step])


def test_invalid_steps_are_hidden(model):
  params, apply = model
  features, proprio, prev_actions, _, _ = _window()
  step_mask = np.array([[0, 0, 1, 1], [1, 1, 1, 1]], np.float32)  # first window starts mid-context
  base = apply(params, features, proprio, prev_actions, step_mask)
  changed = features.copy()
  changed[:, :2] += 3.0
  out = apply(params, changed, proprio, prev_actions, step_mask)
  np.testing.assert_allclose(out[0, 2:], base[0, 2:], atol=1e-6)
  assert not np.allclose(out[1, 2:], base[1, 2:])
  assert bool(jnp.all(jnp.isfinite(out)))


def test_context_and_camera_checks(model):
  params, apply = model
  features, proprio, prev_actions, _, step_mask = _window()
  with pytest.raises(ValueError):
    apply(params, features[:, :, :1], proprio, prev_actions, step_mask)
  shorter = apply(params, features[:, :2], proprio[:, :2], prev_actions[:, :2], step_mask[:, :2])
  assert shorter.shape == (2, 2, 8)


def test_bc_loss_quaternion_sign_and_masking():
  _, _, _, target, _ = _window(batch=2)
  flipped = target.copy()
  flipped[..., 3:7] *= -1
  loss, _ = pol.bc_loss(jnp.asarray(target), jnp.asarray(flipped), jnp.ones((2, 4)))
  assert float(loss) == pytest.approx(0.0, abs=1e-10)
  predicted = target.copy()
  predicted[0, 1, 0] += 2.0  # position error 4 on a valid step
  predicted[1, 3, 7] += 1.0  # gripper error 1 on a masked step
  mask = np.array([[1, 1, 1, 1], [1, 1, 1, 0]], np.float32)
  loss, metrics = pol.bc_loss(jnp.asarray(predicted), jnp.asarray(target), jnp.asarray(mask))
  # sum over valid steps of mean-over-8-dims squared error, averaged over the batch of 2.
  assert float(loss) == pytest.approx(4.0 / 8 / 2, rel=1e-6)
  assert float(metrics["position_sq"]) == pytest.approx(2.0, rel=1e-6)
  assert float(metrics["gripper_sq"]) == pytest.approx(0.0, abs=1e-7)


def test_previous_action_of_either_quaternion_sign_gives_the_same_actions(model):
  # The loss accepts q or -q, so a trained policy may emit either sign, and evaluation feeds its own
  # action back as the next step's previous action; the demos' signs must not be needed.
  params, apply = model
  features, proprio, prev_actions, _, step_mask = _window()
  flipped = prev_actions.copy()
  flipped[0, 2, 3:7] *= -1.0
  same = apply(params, features, proprio, prev_actions, step_mask)
  np.testing.assert_allclose(apply(params, features, proprio, flipped, step_mask), same, rtol=1e-5, atol=1e-6)
  # ... while the rotation itself still matters, and the zero action of an episode's start stays zero.
  turned = prev_actions.copy()
  turned[0, 2, 3:7] = turned[0, 2, [4, 3, 6, 5]]
  assert np.abs(np.asarray(apply(params, features, proprio, turned, step_mask) - same)).max() > 1e-4
  assert not np.any(np.asarray(pol.action_features(jnp.zeros((2, 8)))))


def test_tiny_policy_overfits_demo_windows():
  features, proprio, prev_actions, actions, step_mask = _window(batch=6, seed=1)
  step_mask[0, :2] = 0.0  # one window padded at its start
  batch = dict(features=features, proprio=proprio, prev_actions=prev_actions, actions=actions, step_mask=step_mask)
  params = jax.jit(lambda k: pol.init_policy(k, CONFIG, FEATURES))(key(1))
  optimizer = pol.make_policy_optimizer(learning_rate=2e-3)
  step = jax.jit(pol.make_policy_train_step(CONFIG, optimizer))
  opt_state = optimizer.init(params)
  losses = []
  for _ in range(400):
    params, opt_state, metrics = step(params, opt_state, batch)
    losses.append(float(metrics["loss"]))
  assert np.isfinite(losses).all()
  assert losses[-1] < losses[0] / 100, (losses[0], losses[-1])
