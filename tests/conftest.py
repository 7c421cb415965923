import os

# Tests are compile-bound (an env rollout compiles for 30-90 s, then runs for about a second), and XLA's
# cheapest CPU backend settings halve compile times: test_task_push_button.py took 343 s with the
# defaults and 159 s with these, back to back on the loaded 2-core dev machine.
os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") +
                           " --xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true").strip()

# Must precede any jax import (see mjx_instruct/_platform.py).
import mjx_instruct  # noqa: E402, F401

import jax

_CACHE = os.environ.get("MJX_INSTRUCT_JAX_CACHE", os.path.join(os.path.dirname(__file__), "..", ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", os.path.abspath(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
