"""Process-wide JAX settings: XLA flags that must be in place before jax is imported, and the
persistent compilation cache.

XLA's CPU fusion emitters blow up exponentially with kinematic-tree depth (a 9-link
chain took 19 s per `mjx.kinematics` call instead of ~1 ms), so MJX on CPU is unusable
without `--xla_cpu_use_fusion_emitters=false`. The flag only touches the CPU backend,
so it is harmless on GPU/TPU. XLA aborts the process on flags it does not know, and jaxlib
0.11 (seen on the GPU machine, jax 0.11.2) no longer has this one, so we set it only for the
jaxlib releases that do.

jaxlib 0.10's CPU LAPACK kernels split a batched Cholesky (`lapack_potrf_ffi`, which MJX calls
through `cho_factor` in `factor_m`, the Newton solver and `implicitfast`) over XLA's intra-op
thread pool and block on the pieces; when several such kernels run at once on a pool of one
thread per core, every thread waits and the process hangs (seen on 2-core machines, in the test
suite and in 32-env rollouts; native stacks in README.md). jaxlib 0.11 runs the batch inline.
For jaxlib 0.10 and older we lower Cholesky on CPU without LAPACK: an unrolled column-by-column
factorisation for matrices up to UNROLLED_CHOLESKY_MAX (MJX's mass matrices and Newton Hessians;
it fuses into a few loops, where XLA's own Cholesky op, used above that size, is a slow while
loop). MJX_INSTRUCT_LAPACK_CHOLESKY=1 keeps LAPACK.
"""

import os
import sys
import warnings
from importlib import metadata

CPU_FLAG = "--xla_cpu_use_fusion_emitters=false"
LAST_JAXLIB_WITH_FLAG = (0, 10)


def _jaxlib_version() -> tuple[int, int]:
  try:
    major, minor = metadata.version("jaxlib").split(".")[:2]
    return int(major), int(minor)
  except (metadata.PackageNotFoundError, ValueError):
    return (0, 0)


def configure_xla_flags() -> None:
  flags = os.environ.get("XLA_FLAGS", "")
  if CPU_FLAG in flags or _jaxlib_version() > LAST_JAXLIB_WITH_FLAG:
    return
  if "jax" in sys.modules:
    warnings.warn(
        "jax was imported before mjx_instruct, so XLA_FLAGS could not get "
        f"{CPU_FLAG!r}; MJX on CPU will be ~1000x slower. Import mjx_instruct "
        "first or export XLA_FLAGS yourself.",
        stacklevel=3,
    )
    return
  os.environ["XLA_FLAGS"] = (flags + " " + CPU_FLAG).strip()


LAST_JAXLIB_WITH_LAPACK_FANOUT = (0, 10)
UNROLLED_CHOLESKY_MAX = 64


def unrolled_cholesky(a):
  """Lower Cholesky factor of SPD matrices a (..., n, n), one column per round of array ops."""
  import jax.numpy as jnp
  n = a.shape[-1]
  factor = jnp.zeros_like(a)
  for j in range(n):
    done = factor[..., :, :j]                                             # (..., n, j) columns so far
    column = a[..., :, j] - jnp.einsum("...ik,...k->...i", done, done[..., j, :])
    diagonal = jnp.sqrt(column[..., j])
    below = (jnp.arange(n) > j)
    factor = factor.at[..., :, j].set(jnp.where(below, column / diagonal[..., None], 0.0).at[..., j].set(diagonal))
  return factor


def avoid_lapack_cholesky_hang() -> bool:
  """Lowers `lax.linalg.cholesky` on CPU without LAPACK (see the module docstring), for jaxlibs whose
  LAPACK kernel can hang.

  Returns whether the lowering was replaced. Uses jax internals, so it warns rather than fails
  when they have moved.
  """
  if _jaxlib_version() > LAST_JAXLIB_WITH_LAPACK_FANOUT or os.environ.get("MJX_INSTRUCT_LAPACK_CHOLESKY") == "1":
    return False
  try:
    from jax._src.interpreters import mlir
    from jax._src.lax import linalg
    unrolled = mlir.lower_fun(unrolled_cholesky, multiple_results=False)

    def lowering(ctx, operand):
      small = ctx.avals_in[0].shape[-1] <= UNROLLED_CHOLESKY_MAX
      return (unrolled if small else linalg._cholesky_lowering)(ctx, operand)

    mlir.register_lowering(linalg.cholesky_p, lowering, platform="cpu")
  except (ImportError, AttributeError) as error:
    warnings.warn(f"could not replace jaxlib's LAPACK Cholesky on CPU ({error}); batched MJX rollouts "
                  "may hang on machines with few cores", stacklevel=2)
    return False
  return True


def enable_compilation_cache(default_dir: str) -> str:
  """Keeps compiled XLA programs on disk so that a later process skips their compile.

  An episode rollout compiles for 30-60 s and then runs for seconds, and most runs compile programs
  an earlier run already compiled (another checkpoint of the same config, a re-run). JAX's own
  settings win: JAX_COMPILATION_CACHE_DIR (or jax.config) names the folder, and
  JAX_ENABLE_COMPILATION_CACHE=false turns caching off. Returns the folder in use ('' when off).
  """
  import jax
  if not jax.config.jax_enable_compilation_cache:
    return ""
  if not jax.config.jax_compilation_cache_dir:
    jax.config.update("jax_compilation_cache_dir", os.path.abspath(os.path.expanduser(default_dir)))
  return jax.config.jax_compilation_cache_dir


def user_cache_dir() -> str:
  """$XDG_CACHE_HOME/mjx_instruct, else ~/.cache/mjx_instruct."""
  return os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
                      "mjx_instruct")
