"""Process-wide JAX settings that must be in place before jax is imported.

XLA's CPU fusion emitters blow up exponentially with kinematic-tree depth (a 9-link
chain took 19 s per `mjx.kinematics` call instead of ~1 ms), so MJX on CPU is unusable
without `--xla_cpu_use_fusion_emitters=false`. The flag only touches the CPU backend,
so it is harmless on GPU/TPU. XLA aborts the process on flags it does not know, and jaxlib
0.11 (seen on the GPU machine, jax 0.11.2) no longer has this one, so we set it only for the
jaxlib releases that do.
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
