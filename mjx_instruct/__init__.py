"""mjx_instruct: RLBench-style language-conditioned manipulation on MuJoCo MJX, and InstructRL in JAX.

Stages (data flows one way): sim -> tasks -> data -> models -> train -> eval.
"""

from mjx_instruct._platform import avoid_lapack_cholesky_hang, configure_xla_flags
from mjx_instruct._platform import enable_compilation_cache, user_cache_dir  # noqa: F401  (public)

configure_xla_flags()
avoid_lapack_cholesky_hang()

__version__ = "0.1.0"
