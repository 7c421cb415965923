"""Linear probes: how linearly decodable a property (colour, shape, position bin; or, by regression, an
object's position) is from features.

The issue asks to show that pretrained features encode scene properties better than random init.
A ridge-regression classifier on one-hot labels, solved in closed form, is deterministic, needs no
tuning loop and is enough to compare encoders: fit on train scenes, report held-out accuracy.
`tuned_probe_accuracy` picks the ridge for each encoder on a validation part of the training split,
so neither encoder is judged at a regularisation that suits only the other.
"""

from __future__ import annotations

import numpy as np


def _standardise(x: np.ndarray, stats: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
  x = np.asarray(x, np.float64)
  if stats is None:
    stats = np.stack([x.mean(0), x.std(0) + 1e-6])
  return (x - stats[0]) / stats[1], stats


def _ridge_weights(x: np.ndarray, targets: np.ndarray, ridge: float) -> np.ndarray:
  """Ridge solution for centred targets, ridge relative to the mean diagonal of X^T X. Solved in the
  dual (an N x N system) when there are more features than examples, so wide spatial features fit."""
  scale = ridge * np.sum(x * x) / x.shape[1]
  if x.shape[1] > x.shape[0]:
    return x.T @ np.linalg.solve(x @ x.T + scale * np.eye(x.shape[0]), targets)
  return np.linalg.solve(x.T @ x + scale * np.eye(x.shape[1]), x.T @ targets)


def fit_linear_probe(
    features: np.ndarray, labels: np.ndarray, num_classes: int, ridge: float = 1e-3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """features [N, F], int labels [N] -> (weights [F, C], bias [C], (mean, std) standardisation [2, F]).

  Features are standardised with the training statistics; ridge is relative to the mean diagonal of
  X^T X, so one value works across feature scales.
  """
  x, stats = _standardise(features)
  targets = np.eye(num_classes)[np.asarray(labels)]
  mean_target = targets.mean(0)
  return _ridge_weights(x, targets - mean_target, ridge), mean_target, stats


def probe_accuracy(
    train_features: np.ndarray, train_labels: np.ndarray, test_features: np.ndarray, test_labels: np.ndarray,
    num_classes: int, ridge: float = 1e-3,
) -> float:
  """Held-out accuracy of a linear probe fitted on the training split."""
  weights, bias, stats = fit_linear_probe(train_features, train_labels, num_classes, ridge)
  scores = _standardise(test_features, stats)[0] @ weights + bias
  return float(np.mean(np.argmax(scores, axis=1) == np.asarray(test_labels)))


RIDGES = (1e-3, 1e-2, 1e-1, 1.0)


def _tuned(score, train_features, train_targets, test_features, test_targets, ridges, validation_fraction, best):
  """(held-out score, ridge): the ridge whose score is `best` (np.argmax / np.argmin) on the last
  `validation_fraction` of the training split (fitted on the rest), then refitted on the whole split."""
  fit = int(len(train_features) * (1.0 - validation_fraction))
  if not 0 < fit < len(train_features):
    raise ValueError(f"{len(train_features)} training examples cannot hold out a validation fraction of "
                     f"{validation_fraction}; use more probe scenes")
  scores = [score(train_features[:fit], train_targets[:fit], train_features[fit:], train_targets[fit:], ridge)
            for ridge in ridges]
  ridge = ridges[int(best(scores))]
  return score(train_features, train_targets, test_features, test_targets, ridge), ridge


def tuned_probe_accuracy(
    train_features: np.ndarray, train_labels: np.ndarray, test_features: np.ndarray, test_labels: np.ndarray,
    num_classes: int, ridges: tuple[float, ...] = RIDGES, validation_fraction: float = 0.25,
) -> tuple[float, float]:
  """(held-out accuracy, ridge): the ridge that scores best on the last `validation_fraction` of the
  training split (fitted on the rest), then refitted on the whole training split."""
  def accuracy(fit_x, fit_y, held_x, held_y, ridge):
    return probe_accuracy(fit_x, fit_y, held_x, held_y, num_classes, ridge)
  return _tuned(accuracy, train_features, train_labels, test_features, test_labels, ridges, validation_fraction,
                np.argmax)


def regression_error(train_features: np.ndarray, train_targets: np.ndarray, test_features: np.ndarray,
                     test_targets: np.ndarray, ridge: float = 1e-3) -> float:
  """Mean Euclidean held-out error of a ridge regression of targets [N, T] (e.g. an object's xy) from
  features [N, F], fitted like the classifier above."""
  x, stats = _standardise(train_features)
  y = np.asarray(train_targets, np.float64)
  weights = _ridge_weights(x, y - y.mean(0), ridge)
  predicted = _standardise(test_features, stats)[0] @ weights + y.mean(0)
  return float(np.mean(np.linalg.norm(predicted - np.asarray(test_targets, np.float64), axis=1)))


def tuned_regression_error(
    train_features: np.ndarray, train_targets: np.ndarray, test_features: np.ndarray, test_targets: np.ndarray,
    ridges: tuple[float, ...] = RIDGES, validation_fraction: float = 0.25,
) -> tuple[float, float]:
  """(held-out error, ridge), the ridge chosen on a validation part of the training split as in
  tuned_probe_accuracy."""
  return _tuned(regression_error, train_features, train_targets, test_features, test_targets, ridges,
                validation_fraction, np.argmin)
