"""What every benchmark's JSON records about where it ran, so a figure always names its card."""

import json
import platform

import jax


def write_results(path: str, mesh: jax.sharding.Mesh, results: list[dict]) -> None:
  devices = list(mesh.devices.flat)
  meta = {"backend": jax.default_backend(), "device_kind": devices[0].device_kind,
          "devices": [str(d) for d in devices], "python": platform.python_version(), "jax": jax.__version__}
  with open(path, "w") as f:
    json.dump({"meta": meta, "results": results}, f, indent=2)
  print(f"wrote {path}")
