"""The agent's frame: which screen mode the engine renders and how it becomes the observation.

As in the original benchmark (Chaplot et al. 2018, ``utils/doom.py``), the
engine renders the whole 16:9 view at 400x225 and the observation is that
whole view resized with area interpolation (OpenCV's ``INTER_AREA``, the
function the original calls) to the requested frame, 168x300 by default.
The field of view depends only on the aspect ratio of the screen mode
(``docs/vizdoom-engine.md``), so any 16:9 mode shows the same view; 400x225
also gives the same pixels as the original. A frame larger than 400x225
uses the smallest 16:9 mode that covers it.

Area interpolation from 400x225 is a fixed linear map (each output pixel
averages the input pixels it covers, with fractional weights at its edges).
OpenCV computes it in about 0.1-0.6 ms on the reference machine; a numpy
version of the same map was measured at 0.6-2 ms, Pillow's ``BOX`` filter
differs from it (0/1 weights instead of fractional ones), so OpenCV
(``opencv-python-headless``, part of the ``doom`` extra) it is.
"""

from __future__ import annotations

import numpy as np

from langgoal_envs.extras import missing_extra

try:
    import cv2
except ImportError as _error:  # the optional extra
    raise missing_extra("doom", "the Doom envs (OpenCV, to resize frames as the original does)", _error) from _error

#: The original's screen mode (width, height): ViZDoom's RES_400X225.
ORIGINAL_SCREEN = (400, 225)
#: The original's frame (height, width).
ORIGINAL_FRAME = (168, 300)


def screen_mode(height: int, width: int, modes: "list[tuple[int, int]] | tuple[tuple[int, int], ...]") -> tuple[int, int]:
    """The engine mode ``(w, h)`` for frames of ``height x width``: 400x225, or the smallest 16:9 mode covering them.

    ``modes``: the engine's screen modes (``(w, h)`` pairs).
    """
    if not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 16 for v in (height, width)):
        raise ValueError(f"frame_shape=({height!r}, {width!r}); height and width must be ints >= 16")
    wide = sorted((m for m in modes if m[0] * 9 == m[1] * 16 and m[0] >= ORIGINAL_SCREEN[0]), key=lambda m: m[0])
    covering = [m for m in wide if m[0] >= width and m[1] >= height]
    if not covering:
        raise ValueError(f"frame_shape=({height}, {width}) is larger than every 16:9 ViZDoom mode (max {wide[-1]})")
    return covering[0]


def area_resize(screen: np.ndarray, height: int, width: int) -> np.ndarray:
    """The whole ``screen`` (H, W, 3 uint8) resized to ``height x width`` with area interpolation (a new array)."""
    if screen.shape[:2] == (height, width):
        return screen.copy()
    return cv2.resize(screen, (width, height), interpolation=cv2.INTER_AREA)
