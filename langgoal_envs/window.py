"""A pygame window that shows an RGB frame with lines of text under it.

Shared by every env family's ``render_mode="human"`` and by ``langgoal play``.
pygame is imported lazily so that headless users never load SDL.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

TEXT_LINE_HEIGHT = 22


class Window:
    """A resizable-on-demand window: ``show(frame, lines)`` draws, ``close()`` frees it."""

    def __init__(self, title: str, fps: int) -> None:
        self.title = title
        self.fps = fps
        self._screen = None
        self._clock = None
        self._font = None

    def show(self, frame: np.ndarray, lines: Sequence[str] = ()) -> None:
        """Draw ``frame`` (H, W, 3 uint8) with ``lines`` below it and pace to ``fps``."""
        import pygame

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
