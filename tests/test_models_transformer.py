import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_instruct.models import transformer as tfm


def test_sincos_1d_matches_formula():
  dim, length = 8, 5
  table = tfm.sincos_positions_1d(dim, length)
  pos, i = 3, 2
  omega = 1.0 / 10000 ** (i / (dim / 2))
  assert table.shape == (length, dim)
  np.testing.assert_allclose(table[pos, i], np.sin(pos * omega), rtol=1e-6)
  np.testing.assert_allclose(table[pos, dim // 2 + i], np.cos(pos * omega), rtol=1e-6)


def test_sincos_2d_layout_column_half_first():
  dim, rows, cols = 16, 3, 4
  table = tfm.sincos_positions_2d(dim, rows, cols)
  assert table.shape == (rows * cols, dim)
  for r in range(rows):
    for c in range(cols):
      index = r * cols + c  # row-major patches
      np.testing.assert_allclose(table[index, : dim // 2], tfm.sincos_1d(dim // 2, np.array([c]))[0])
      np.testing.assert_allclose(table[index, dim // 2:], tfm.sincos_1d(dim // 2, np.array([r]))[0])


def test_patchify_order_and_inverse():
  images = np.arange(2 * 4 * 6 * 3).reshape(2, 4, 6, 3)
  patches = tfm.patchify(jnp.asarray(images), 2)
  assert patches.shape == (2, 6, 12)
  # Patch (row 1, col 2) is index 1 * 3 + 2; its pixels flatten as (row, col, channel).
  np.testing.assert_array_equal(patches[0, 5], images[0, 2:4, 4:6].reshape(-1))
  np.testing.assert_array_equal(tfm.unpatchify(patches, 2, 2, 3), images)
  with pytest.raises(ValueError):
    tfm.patchify(jnp.zeros((1, 5, 4, 3)), 2)


def test_select_layers():
  assert tfm.select_layers(24, "all") == tuple(range(24))
  assert tfm.select_layers(24, "last") == (23,)
  assert tfm.select_layers(24, "second_to_last") == (22,)
  assert tfm.select_layers(24, "first:8") == tuple(range(8))
  assert tfm.select_layers(24, "last:8") == tuple(range(16, 24))
  for bad in ("last:25", "middle", "first:0"):
    with pytest.raises(ValueError):
      tfm.select_layers(24, bad)


def test_masked_keys_do_not_matter():
  encoder = tfm.Encoder(width=16, depth=2, heads=2)
  x = jax.random.normal(jax.random.PRNGKey(0), (2, 6, 16))
  padding = jnp.array([[0, 0, 0, 0, 1, 1], [0, 0, 0, 0, 0, 0]], jnp.float32)
  params = encoder.init(jax.random.PRNGKey(1), x)
  mask = tfm.key_mask_from_padding(padding)
  out, hidden = encoder.apply(params, x, mask)
  assert out.shape == (2, 6, 16) and len(hidden) == 2
  perturbed = x.at[0, 4:].add(100.0)
  out2, _ = encoder.apply(params, perturbed, mask)
  np.testing.assert_allclose(out2[0, :4], out[0, :4], atol=1e-5)
  pooled = tfm.masked_mean(out, padding)
  np.testing.assert_allclose(pooled[0], out[0, :4].mean(0), atol=1e-6)
