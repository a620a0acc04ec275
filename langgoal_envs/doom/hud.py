"""The composition HUD (appendix B.3): a black rectangle at the bottom left of the frame
holding a small thumbnail of each object reached so far (up to 2).

Thumbnails are real renders: once per process and size, a short-lived engine
with the labels buffer renders each class alone in the room, the labels
buffer cuts the object's pixels out (background black), and the crop is
scaled (nearest neighbour) into a square slot. Engines that play episodes
never enable the labels buffer, which would slow them down.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from langgoal_envs.doom.objects import OBJECTS

#: Slots in the HUD (the composition episode ends at the second object).
HUD_SLOTS = 2
#: Thumbnail side as a fraction of the frame height.
THUMB_FRACTION = 0.2
PAD = 2


def resize_nearest(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """Nearest-neighbour resize of an (H, W, C) array."""
    rows = (np.arange(height) * image.shape[0] // height).astype(np.intp)
    cols = (np.arange(width) * image.shape[1] // width).astype(np.intp)
    return image[rows[:, None], cols[None, :]]


def thumb_size(frame_height: int) -> int:
    """Side in pixels of a thumbnail for frames ``frame_height`` tall."""
    return max(8, int(round(frame_height * THUMB_FRACTION)))


@cache
def thumbnails(size: int) -> np.ndarray:
    """``(18, size, size, 3)`` uint8: every object class rendered, cut out and scaled to ``size``."""
    from langgoal_envs.doom.game import DoomEngine

    engine = DoomEngine(384, 320, 240, labels=True)
    out = np.zeros((len(OBJECTS), size, size, 3), dtype=np.uint8)
    try:
        for c, obj in enumerate(OBJECTS):
            engine.start([(c, 192, 288)], (192.0, 64.0, 90.0))  # far enough that tall torches fit
            state = engine.game.get_state()
            label = next(lab for lab in state.labels if lab.object_name == obj.engine_name)
            x, y, w, h = label.x, label.y, label.width, label.height
            crop = state.screen_buffer[y : y + h, x : x + w].copy()
            crop[state.labels_buffer[y : y + h, x : x + w] != label.value] = 0
            scale = size / max(w, h)
            th, tw = max(1, int(round(h * scale))), max(1, int(round(w * scale)))
            oy, ox = (size - th) // 2, (size - tw) // 2
            out[c, oy : oy + th, ox : ox + tw] = resize_nearest(crop, th, tw)
    finally:
        engine.close()
    return out


class Hud:
    """Draws the HUD into frames of ``frame_height x frame_width`` (in place)."""

    def __init__(self, frame_height: int, frame_width: int) -> None:
        self.size = thumb_size(frame_height)
        self.height = self.size + 2 * PAD
        self.width = HUD_SLOTS * self.size + (HUD_SLOTS + 1) * PAD
        if self.height > frame_height or self.width > frame_width:
            raise ValueError(f"a {frame_height}x{frame_width} frame is too small for the HUD ({self.height}x{self.width})")
        self.thumbs = thumbnails(self.size)
        self.top = frame_height - self.height

    def draw(self, frame: np.ndarray, reached_classes: tuple[int, ...]) -> np.ndarray:
        """Black rectangle at the bottom left with the first two reached classes' thumbnails."""
        frame[self.top :, : self.width] = 0
        for slot, c in enumerate(reached_classes[:HUD_SLOTS]):
            x = PAD + slot * (self.size + PAD)
            frame[self.top + PAD : self.top + PAD + self.size, x : x + self.size] = self.thumbs[c]
        return frame
