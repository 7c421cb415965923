import os

# Tests are compile-bound (an env rollout compiles for 30-90 s, then runs for a few seconds). Skipping LLVM's
# expensive passes is the best trade on the 2-core machine: test_task_open_drawer.py + test_task_push_button.py took
# 303 s with XLA's defaults, 222 s with this flag, and 319 s with --xla_backend_optimization_level=0 added (its
# unoptimised code runs a 32-env rollout 3x slower, which outweighs the faster compile), cold cache, back to back.
os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_llvm_disable_expensive_passes=true").strip()

# Must precede any jax import (see mjx_instruct/_platform.py).
import mjx_instruct  # noqa: E402, F401

import jax

_CACHE = os.environ.get("MJX_INSTRUCT_JAX_CACHE", os.path.join(os.path.dirname(__file__), "..", ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", os.path.abspath(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def pytest_addoption(parser):
  parser.addoption("--all-tasks", action="store_true",
                   help="roll out every task's expert and wrong plans, not only task_harness.CORE_TASKS "
                        "(two to six CPU-minutes a task)")


def pytest_collection_modifyitems(config, items):
  """Deselects the rollout tests of tasks outside CORE_TASKS unless --all-tasks is given."""
  if config.getoption("--all-tasks"):
    return
  from task_harness import CORE_TASKS
  outside = [item for item in items if (mark := item.get_closest_marker("rollout")) and mark.args[0] not in CORE_TASKS]
  if outside:
    config.hook.pytest_deselected(items=outside)
    items[:] = [item for item in items if item not in outside]


def pytest_terminal_summary(terminalreporter, config):
  if not config.getoption("--all-tasks"):
    terminalreporter.write_line("Rollouts of tasks outside task_harness.CORE_TASKS were deselected; "
                                "`pytest --all-tasks -n auto tests` runs them all.")
