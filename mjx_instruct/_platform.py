"""Process-wide JAX settings that must be in place before jax is imported.

XLA's CPU fusion emitters blow up exponentially with kinematic-tree depth (a 9-link
chain took 19 s per `mjx.kinematics` call instead of ~1 ms), so MJX on CPU is unusable
without `--xla_cpu_use_fusion_emitters=false`. The flag only touches the CPU backend,
so it is harmless on GPU/TPU and we always set it.
"""

import os
import sys
import warnings

CPU_FLAG = "--xla_cpu_use_fusion_emitters=false"


def configure_xla_flags() -> None:
  flags = os.environ.get("XLA_FLAGS", "")
  if CPU_FLAG in flags:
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
