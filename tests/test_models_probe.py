import jax
import numpy as np

from mjx_instruct.models import m3ae
from mjx_instruct.models import probe


def test_probe_separates_clusters_and_not_noise():
  rng = np.random.default_rng(0)
  labels = rng.integers(0, 4, 400)
  centres = rng.normal(size=(4, 16)) * 3
  features = centres[labels] + rng.normal(size=(400, 16))
  assert probe.probe_accuracy(features[:300], labels[:300], features[300:], labels[300:], 4) > 0.95
  noise = rng.normal(size=(400, 16))
  assert probe.probe_accuracy(noise[:300], labels[:300], noise[300:], labels[300:], 4) < 0.45


def test_probe_reads_quadrant_from_m3ae_features():
  # Where a square sits is a linear function of the patch features; the probe must find it.
  config = m3ae.m3ae_config("tiny/16", width=32, depth=2, heads=2, vocab_size=8)
  params = jax.jit(lambda k: m3ae.init_m3ae_encoder(k, config, 32, 1))(jax.random.key(0, impl="rbg"))
  rng = np.random.default_rng(1)
  quadrant = rng.integers(0, 4, 160)
  images = np.full((160, 32, 32, 3), 128, np.uint8)
  for i, q in enumerate(quadrant):
    row, col = divmod(q, 2)
    images[i, row * 16:(row + 1) * 16, col * 16:(col + 1) * 16] = rng.integers(0, 256, 3)
  features = np.asarray(jax.jit(lambda x: m3ae.encode_multiscale(params, x, None, None, config=config))(images))
  assert probe.probe_accuracy(features[:120], quadrant[:120], features[120:], quadrant[120:], 4) > 0.9


def test_tuned_probe_picks_the_ridge_that_validates_best():
  # A weak signal spread over 100 noisy dimensions and fewer examples than dimensions: an
  # unregularised fit chases the noise, a strong ridge averages the signal.
  rng = np.random.default_rng(2)
  labels = rng.integers(0, 2, 200)
  features = (2 * labels[:, None] - 1) * 0.25 + rng.normal(size=(200, 100))
  accuracy, ridge = probe.tuned_probe_accuracy(features[:120], labels[:120], features[120:], labels[120:], 2,
                                               ridges=(1e-6, 1.0))
  assert ridge == 1.0
  assert accuracy == probe.probe_accuracy(features[:120], labels[:120], features[120:], labels[120:], 2, 1.0)
  assert accuracy > probe.probe_accuracy(features[:120], labels[:120], features[120:], labels[120:], 2, 1e-6) + 0.1


def test_regression_probe_recovers_a_linear_target_and_not_noise():
  rng = np.random.default_rng(2)
  features = rng.normal(size=(300, 12))
  targets = features[:, :2] @ np.array([[1.0, -0.5], [0.3, 2.0]]) + 0.5
  assert probe.regression_error(features[:200], targets[:200], features[200:], targets[200:]) < 0.01
  noise = rng.normal(size=(300, 12))
  error, _ = probe.tuned_regression_error(noise[:200], targets[:200], noise[200:], targets[200:])
  spread = np.mean(np.linalg.norm(targets[200:] - targets[:200].mean(0), axis=1))
  assert error > 0.9 * spread


def test_wide_features_solve_in_the_dual_with_the_same_answer():
  # More features than examples takes the N x N route; it must equal the primal solution.
  rng = np.random.default_rng(3)
  features, targets = rng.normal(size=(40, 60)), rng.normal(size=(40, 2))
  x, _ = probe._standardise(features)
  dual = probe._ridge_weights(x, targets, 0.1)
  scale = 0.1 * np.sum(x * x) / x.shape[1]
  primal = np.linalg.solve(x.T @ x + scale * np.eye(60), x.T @ targets)
  np.testing.assert_allclose(dual, primal, rtol=1e-6, atol=1e-9)
