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


class Pressed:
    """What a backend has sent down and not yet up, so that its ``close`` lets go of it even
    when the safety layer above could not (every backend's close releases what it pressed)."""

    def __init__(self):
        self._down: dict[tuple[str, str], float] = {}
        self._last_t_s = 0.0

    def note(self, kind: str, name: str, down: bool, t_s: float) -> None:
        """A key or button op went out."""
        self._last_t_s = t_s
        if down:
            self._down[(kind, name)] = t_s
        else:
            self._down.pop((kind, name), None)

    def release_all(self, key, button) -> list[str]:
        """Send every release still owed through ``key``/``button``; returns what failed."""
        failed = []
        for kind, name in reversed(list(self._down)):
            try:
                (key if kind == "key" else button)(name, False, self._last_t_s)
            except Exception:  # noqa: BLE001 - the backend is closing; try the others
                failed.append(f"{kind} {name}")
        return failed

