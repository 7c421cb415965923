"""Process-wide JAX settings made by `import mjx_instruct` (see mjx_instruct/_platform.py)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_instruct import _platform


def test_unrolled_cholesky_matches_numpy_on_batches():
  rng = np.random.default_rng(0)
  m = rng.normal(size=(6, 11, 11))
  a = m @ m.transpose(0, 2, 1) + 11 * np.eye(11)
  factor = jax.jit(_platform.unrolled_cholesky)(jnp.asarray(a, jnp.float32))
  np.testing.assert_allclose(np.asarray(factor), np.linalg.cholesky(a), atol=1e-5)


@pytest.mark.skipif(jax.default_backend() != "cpu" or _platform._jaxlib_version() > _platform.LAST_JAXLIB_WITH_LAPACK_FANOUT,
                    reason="the LAPACK Cholesky is only replaced on CPU for jaxlib <= 0.10")
def test_batched_cholesky_on_cpu_calls_no_lapack():
  a = jnp.broadcast_to(4.0 * jnp.eye(9), (3, 9, 9))
  lowered = jax.jit(lambda a: jax.scipy.linalg.cho_factor(a)[0]).lower(a)
  assert "potrf" not in lowered.as_text()
  np.testing.assert_allclose(np.asarray(lowered.compile()(a)), 2.0 * np.broadcast_to(np.eye(9), (3, 9, 9)), atol=1e-6)
