"""The one small interface every output backend implements, and the JSON form of an op.

Operations are keys and buttons going down or up, relative pointer motion and scroll
steps; each carries the stream time it belongs to (``t_s``, the sensor clock) so that a
dry run can be compared with another. Backends do not decide anything: holding, releasing
and rate limits are the safety layer's work (hmi/actions/safety.py).
"""

from __future__ import annotations

from typing import Protocol

from hmi.vocabulary import Button

BUTTONS = tuple(b.value for b in Button)
DEFAULT_SCREEN_PX = (1920, 1080)


class OutputBackend(Protocol):
    """What every output backend offers: key and button presses and releases, pointer moves,
    scrolls, its screen size, and close."""

    name: str
    screen_px: tuple[int, int]
    """(width, height) of the screen the pointer moves on, pixels."""

    def key(self, key: str, down: bool, t_s: float) -> None: ...

    def button(self, button: str, down: bool, t_s: float) -> None: ...

    def move(self, dx_px: int, dy_px: int, t_s: float) -> None: ...

    def scroll(self, steps: int, t_s: float) -> None: ...

    def flush(self) -> None: ...

    def close(self) -> None: ...
