"""A pygame window that shows an RGB frame with lines of text under it.

Shared by every env family's ``render_mode="human"`` and by ``langgoal play``.
pygame is imported lazily so that headless users never load SDL.

The envs draw wherever SDL can, as Gymnasium's own envs do: on a machine
without a display that is SDL's invisible ``offscreen`` driver, so checkers
and headless runs of ``render_mode="human"`` work. Only ``langgoal play``,
which waits for a person's keys, refuses to start there (:func:`open_display`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

TEXT_LINE_HEIGHT = 22
MIN_FRAME_WIDTH = 600  # small frames (Doom 300x168, KGW 288x288) are shown at the largest integer multiple that fits this width
#: SDL's drivers that draw nowhere a person can see.
INVISIBLE_DRIVERS = frozenset({"dummy", "offscreen"})


class NoDisplayError(RuntimeError):
    """No display to show a window on (SDL fell back to an invisible driver)."""


def open_display() -> None:
    """Initialise pygame's display, or raise :class:`NoDisplayError` if nobody could see it.

    On a machine without a display SDL silently picks its ``offscreen`` driver, and a
    window there waits forever for keys no one can press. An invisible driver is only
    accepted when asked for by name (``SDL_VIDEODRIVER=dummy``: scripted or headless use,
    e.g. tests that post key events).
    """
    import pygame

    pygame.display.init()
    driver = pygame.display.get_driver()
    if driver in INVISIBLE_DRIVERS and os.environ.get("SDL_VIDEODRIVER", "").lower() != driver:
        pygame.display.quit()
        raise NoDisplayError(
            f"no display to open a window on (SDL chose its {driver!r} driver; DISPLAY={os.environ.get('DISPLAY')!r}). "
            "Run it where a desktop is available, or under a virtual one (`xvfb-run langgoal play ...`); "
            "set SDL_VIDEODRIVER=dummy (as the README and the tests do) to run without a visible window on purpose"
        )


def upscale(frame: np.ndarray, min_width: int = MIN_FRAME_WIDTH) -> np.ndarray:
    """``frame`` enlarged by the largest integer factor that keeps it within ``min_width`` (nearest neighbour; >= 1)."""
    factor = max(1, min_width // frame.shape[1])
    return frame if factor == 1 else np.repeat(np.repeat(frame, factor, axis=0), factor, axis=1)


class Window:
    """A resizable-on-demand window: ``show(frame, lines)`` draws, ``close()`` frees it."""

    def __init__(self, title: str, fps: int) -> None:
        self.title = title
        self.fps = fps
        self._screen = None
        self._clock = None
        self._font = None

    def show(self, frame: np.ndarray, lines: Sequence[str] = ()) -> None:
        """Draw ``frame`` (H, W, 3 uint8, enlarged when small) with ``lines`` below it and pace to ``fps``.

        Draws on the display SDL chose, an invisible one included (module doc).
        """
        import pygame

        frame = upscale(frame)
        h, w = frame.shape[:2]
        size = (max(w, 360), h + TEXT_LINE_HEIGHT * max(len(lines), 1) + 8)
        if self._screen is None or self._screen.get_size() != size:
            pygame.init()
            pygame.display.set_caption(self.title)
            self._screen = pygame.display.set_mode(size)
            self._clock = pygame.time.Clock()
            self._font = pygame.font.Font(None, 22)
        self._screen.fill((0, 0, 0))
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(frame.transpose(1, 0, 2)))
        self._screen.blit(surface, (0, 0))
        for i, line in enumerate(lines):
            text = self._font.render(line, True, (255, 255, 255))
            self._screen.blit(text, (6, h + 4 + i * TEXT_LINE_HEIGHT))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.fps)

    @property
    def is_open(self) -> bool:
        """Whether the window has been created and not closed."""
        return self._screen is not None

    def close(self) -> None:
        """Close the window; safe to call more than once."""
        if self._screen is not None:
            import pygame

            pygame.display.quit()
            self._screen = None
