"""Linear probe: how linearly decodable a property (colour, shape, position bin) is from features.

The issue asks to show that pretrained features encode scene properties better than random init.
A ridge-regression classifier on one-hot labels, solved in closed form, is deterministic, needs no
tuning loop and is enough to compare encoders: fit on train scenes, report held-out accuracy.
`tuned_probe_accuracy` picks the ridge for each encoder on a validation part of the training split,
so neither encoder is judged at a regularisation that suits only the other.
"""

from __future__ import annotations

import numpy as np


def fit_linear_probe(
    features: np.ndarray, labels: np.ndarray, num_classes: int, ridge: float = 1e-3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """features [N, F], int labels [N] -> (weights [F, C], bias [C], (mean, std) standardisation [2, F]).

  Features are standardised with the training statistics; ridge is relative to the mean diagonal of
  X^T X, so one value works across feature scales.
  """
  x = np.asarray(features, np.float64)
  stats = np.stack([x.mean(0), x.std(0) + 1e-6])
  x = (x - stats[0]) / stats[1]
  targets = np.eye(num_classes)[np.asarray(labels)]
  gram = x.T @ x
  regulariser = ridge * np.trace(gram) / gram.shape[0] * np.eye(gram.shape[0])
  mean_target = targets.mean(0)
  weights = np.linalg.solve(gram + regulariser, x.T @ (targets - mean_target))
  return weights, mean_target, stats


def probe_accuracy(
    train_features: np.ndarray, train_labels: np.ndarray, test_features: np.ndarray, test_labels: np.ndarray,
    num_classes: int, ridge: float = 1e-3,
) -> float:
  """Held-out accuracy of a linear probe fitted on the training split."""
  weights, bias, stats = fit_linear_probe(train_features, train_labels, num_classes, ridge)
  scores = ((np.asarray(test_features, np.float64) - stats[0]) / stats[1]) @ weights + bias
  return float(np.mean(np.argmax(scores, axis=1) == np.asarray(test_labels)))


RIDGES = (1e-3, 1e-2, 1e-1, 1.0)


def tuned_probe_accuracy(
    train_features: np.ndarray, train_labels: np.ndarray, test_features: np.ndarray, test_labels: np.ndarray,
    num_classes: int, ridges: tuple[float, ...] = RIDGES, validation_fraction: float = 0.25,
) -> tuple[float, float]:
  """(held-out accuracy, ridge): the ridge that scores best on the last `validation_fraction` of the
  training split (fitted on the rest), then refitted on the whole training split."""
  fit = int(len(train_features) * (1.0 - validation_fraction))
  if not 0 < fit < len(train_features):
    raise ValueError(f"{len(train_features)} training examples cannot hold out a validation fraction of "
                     f"{validation_fraction}; use more probe scenes")
  scores = [probe_accuracy(train_features[:fit], train_labels[:fit], train_features[fit:], train_labels[fit:],
                           num_classes, ridge) for ridge in ridges]
  ridge = ridges[int(np.argmax(scores))]
  return probe_accuracy(train_features, train_labels, test_features, test_labels, num_classes, ridge), ridge
