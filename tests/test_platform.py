"""Process-wide JAX settings made by `import mjx_instruct` (see mjx_instruct/_platform.py)."""

import subprocess
import sys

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


@pytest.fixture
def restore_cache_config():
  saved = jax.config.jax_compilation_cache_dir, jax.config.jax_enable_compilation_cache
  yield
  jax.config.update("jax_compilation_cache_dir", saved[0])
  jax.config.update("jax_enable_compilation_cache", saved[1])


def test_compilation_cache_defaults_but_defers_to_jax_settings(restore_cache_config, tmp_path, monkeypatch):
  jax.config.update("jax_compilation_cache_dir", None)
  assert _platform.enable_compilation_cache(str(tmp_path / "a")) == str(tmp_path / "a")
  assert jax.config.jax_compilation_cache_dir == str(tmp_path / "a")
  # A folder already chosen (JAX_COMPILATION_CACHE_DIR, jax.config) stays.
  assert _platform.enable_compilation_cache(str(tmp_path / "b")) == str(tmp_path / "a")
  jax.config.update("jax_enable_compilation_cache", False)  # JAX_ENABLE_COMPILATION_CACHE=false
  assert _platform.enable_compilation_cache(str(tmp_path / "b")) == ""
  monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
  assert _platform.user_cache_dir() == str(tmp_path / "mjx_instruct")


def test_importing_the_package_leaves_the_backend_unstarted():
  """Multi-host runs call jax.distributed.initialize after importing us, which jax allows only while no
  backend has started: no module may make arrays at import time."""
  script = ("import importlib, pkgutil, mjx_instruct\n"
            "from jax._src import xla_bridge\n"
            "for m in pkgutil.walk_packages(mjx_instruct.__path__, 'mjx_instruct.'):\n"
            "  importlib.import_module(m.name)\n"
            "  assert not xla_bridge.backends_are_initialized(), f'importing {m.name} started the backend'\n")
  result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
  assert result.returncode == 0, result.stderr[-2000:]
