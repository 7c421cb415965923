"""What every benchmark's JSON records about where it ran, so a figure always names its card."""

import json
import platform

import jax


def write_results(path: str, devices: list, results: list[dict], **meta) -> None:
  """{"meta": where it ran (+ `meta`), "results": results} to `path`; `devices` those the benchmark used."""
  meta = {"backend": jax.default_backend(), "device_kind": devices[0].device_kind,
          "devices": [str(d) for d in devices], "python": platform.python_version(), "jax": jax.__version__,
          **meta}
  with open(path, "w") as f:
    json.dump({"meta": meta, "results": results}, f, indent=2, default=str)
  print(f"wrote {path}")
