"""Random layouts in JAX: object positions on a spawn plane with a minimum spacing."""

import jax
import jax.numpy as jnp

_CANDIDATES = 64  # rejection sampling with a fixed budget, so shapes stay static


def sample_separated(rng, count: int, low, high, min_distance: float, avoid=None):
  """(count, 2) xy positions uniform in the box [low, high], pairwise at least `min_distance` apart.

  Also keeps that distance from any (k, 2) points in `avoid`. Sequential rejection sampling with
  _CANDIDATES tries per object; if none qualifies (an over-full plane), the candidate farthest
  from the others is taken, so the function never fails inside jit.
  """
  low, high = jnp.asarray(low, jnp.float32), jnp.asarray(high, jnp.float32)
  placed = jnp.full((count, 2), 1e3, jnp.float32)
  if avoid is not None:
    placed = jnp.concatenate([jnp.asarray(avoid, jnp.float32).reshape(-1, 2), placed], axis=0)
  offset = placed.shape[0] - count

  def place(i, carry):
    placed, rng = carry
    rng, key = jax.random.split(rng)
    cand = jax.random.uniform(key, (_CANDIDATES, 2), minval=low, maxval=high)
    gaps = jnp.min(jnp.linalg.norm(cand[:, None] - placed[None], axis=-1), axis=1)
    ok = gaps >= min_distance
    choice = jnp.where(jnp.any(ok), jnp.argmax(ok), jnp.argmax(gaps))
    return placed.at[offset + i].set(cand[choice]), rng

  placed, _ = jax.lax.fori_loop(0, count, place, (placed, rng))
  return placed[offset:]


def sample_distinct(rng, count: int, num_choices: int, exclude):
  """`count` distinct integers in [0, num_choices) other than `exclude` (a traced int, or an array of them;
  entries outside the range exclude nothing)."""
  scores = jax.random.uniform(rng, (num_choices,))
  excluded = jnp.any(jnp.arange(num_choices)[:, None] == jnp.atleast_1d(exclude)[None, :], axis=1)
  scores = jnp.where(excluded, -1.0, scores)
  return jnp.argsort(-scores)[:count]


def nearest_first(points, reference):
  """Indices ordering (n, 2+) points by their distance on the table (xy) to `reference`, nearest first.

  An expert choosing among objects that look alike must take them in an order the scene shows; index
  order is invisible in the images, so a policy cloning it would be asked to average over the objects.
  """
  points, reference = jnp.asarray(points), jnp.asarray(reference)
  return jnp.argsort(jnp.linalg.norm(points[:, :2] - reference[:2], axis=1))
