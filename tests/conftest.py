import os

# Must precede any jax import (see mjx_instruct/_platform.py).
import mjx_instruct  # noqa: F401

import jax

_CACHE = os.environ.get("MJX_INSTRUCT_JAX_CACHE", os.path.join(os.path.dirname(__file__), "..", ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", os.path.abspath(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
