"""Writing rendered frames to PNG and GIF files (Pillow)."""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np
from PIL import Image


def _to_uint8_rgb(rgb) -> np.ndarray:
  """uint8 [H, W, 3] from a uint8 image or a float image in [0, 1] (numpy or jax)."""
  image = np.asarray(rgb)
  if image.ndim != 3 or image.shape[-1] != 3:
    raise ValueError(f"expected an RGB image of shape [H, W, 3], got {image.shape}")
  if image.dtype != np.uint8:
    image = np.round(np.clip(image, 0.0, 1.0) * 255).astype(np.uint8)
  return image


def save_png(path: str | os.PathLike, rgb) -> None:
  """Saves one image [H, W, 3] (uint8, or float in [0, 1]) as a PNG."""
  Image.fromarray(_to_uint8_rgb(rgb)).save(path, format="PNG")


def save_gif(path: str | os.PathLike, frames: Sequence, fps: float = 10.0) -> None:
  """Saves frames [T][H, W, 3] (uint8, or float in [0, 1]) as a looping GIF at `fps` frames per second."""
  if len(frames) == 0:
    raise ValueError("save_gif needs at least one frame")
  if not fps > 0:
    raise ValueError(f"fps must be positive, got {fps!r}")
  images = [Image.fromarray(_to_uint8_rgb(f)) for f in frames]
  # GIF frame durations are whole milliseconds.
  images[0].save(
      path, format="GIF", save_all=True, append_images=images[1:], duration=max(1, round(1000 / fps)), loop=0
  )
