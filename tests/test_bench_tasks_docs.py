"""The per-task docs page that benchmarks/bench_tasks.py writes from its measurements."""

import importlib.util
import os

from mjx_instruct.tasks import registry

_SPEC = importlib.util.spec_from_file_location(
    "bench_tasks", os.path.join(os.path.dirname(__file__), "..", "benchmarks", "bench_tasks.py"))
bench_tasks = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(bench_tasks)


def test_docs_page_has_a_row_and_the_docstring_of_every_measured_task(tmp_path):
  rows = [{"task": name, "groups": list(registry.groups_of(name)), "variations": 3, "expert_success": 0.5,
           "episodes": 8, "demos_per_s": 12.0, "mean_macro_steps": None if name == "close_box" else 4.25,
           "max_steps": 6, "example_instructions": ["one", "two"], "thumbnails": [f"tasks/{name}_wrist.png"]}
          for name in ("stack_blocks", "close_box")]
  out = tmp_path / "results.json"
  bench_tasks.save_results(str(out), "test device", rows)
  assert bench_tasks.load_results(str(out))["rows"] == rows
  text = open(bench_tasks.write_docs(rows, str(tmp_path), "test device", ["open_box"])).read()
  assert "Not yet measured (a re-run of the same command measures them): `open_box`." in text
  assert "| `close_box` | Motion planner | 3 | 50.0% | 8 | 12 | - (6) | one; two | ![wrist](tasks/close_box_wrist.png) |" in text
  assert "4.2 (6)" in text or "4.3 (6)" in text
  for name in ("stack_blocks", "close_box"):
    assert f"### `{name}`" in text and f"{name}: " in text  # the module docstring's first line
  assert text.index("`close_box`") < text.index("`stack_blocks`")
