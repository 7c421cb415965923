"""Success-rate statistics: Wilson score intervals and per-group summaries."""

from __future__ import annotations

import math

import numpy as np

Z95 = 1.959963984540054


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
  """95% Wilson score interval for a binomial proportion; (0, 1) when there are no trials.

  Unlike the normal approximation it stays inside [0, 1] and is sensible at 0% and 100%
  (e.g. 0/500 -> [0, 0.0076]).
  """
  if trials <= 0:
    return 0.0, 1.0
  p = successes / trials
  denom = 1 + z * z / trials
  centre = (p + z * z / (2 * trials)) / denom
  half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
  # At 0 and n successes the bound is exactly 0 (or 1); rounding would leave ~1e-19.
  low = 0.0 if successes == 0 else max(0.0, centre - half)
  high = 1.0 if successes == trials else min(1.0, centre + half)
  return low, high


def summarize(success: np.ndarray) -> dict:
  """bool [N] -> {"success", "ci_low", "ci_high", "episodes"}."""
  success = np.asarray(success, bool)
  n, k = int(success.size), int(success.sum())
  low, high = wilson_interval(k, n)
  return {"success": k / n if n else float("nan"), "ci_low": low, "ci_high": high, "episodes": n}


def grouped(success: np.ndarray, groups: np.ndarray) -> dict[int, dict]:
  """summarize() per distinct value of groups (e.g. variation), keys sorted."""
  return {int(g): summarize(success[groups == g]) for g in np.unique(groups)}
