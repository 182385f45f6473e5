"""The dry-run backend: every op as one JSON line, on a simulated screen.

It keeps the pointer position on a screen of ``screen_px`` (starting in the middle,
clamped at the edges, as a real pointer is), and writes it with every op, so a run can be
checked and compared without any display. Lines look like
``{"t_s": 12.35, "op": "button", "button": "left", "down": true, "x_px": 960, "y_px": 540}``.
"""

from __future__ import annotations

import json
from typing import TextIO

from hmi.output.backend import DEFAULT_SCREEN_PX, Pressed


class DryRunOutput:
    """The dry-run backend: every operation as a JSON line (with a simulated pointer position),
    nothing sent to the computer."""

    name = "dry-run"

    def __init__(self, stream: TextIO, screen_px: tuple[int, int] = DEFAULT_SCREEN_PX,
                 moves: bool = True):
        self.screen_px = screen_px
        self._out = stream
        self._moves = moves
        self.x_px, self.y_px = screen_px[0] // 2, screen_px[1] // 2
        self._pressed = Pressed()

    def _write(self, t_s: float, op: str, **fields) -> None:
        record = {"t_s": round(t_s, 3), "op": op, **fields, "x_px": self.x_px, "y_px": self.y_px}
        self._out.write(json.dumps(record) + "\n")

    def key(self, key: str, down: bool, t_s: float) -> None:
        self._write(t_s, "key", key=key, down=down)
        self._pressed.note("key", key, down, t_s)
        self._out.flush()  # a key is worth a line on disk at once

    def button(self, button: str, down: bool, t_s: float) -> None:
        self._write(t_s, "button", button=button, down=down)
        self._pressed.note("button", button, down, t_s)
        self._out.flush()

    def move(self, dx_px: int, dy_px: int, t_s: float) -> None:
        self.x_px = min(max(self.x_px + dx_px, 0), self.screen_px[0] - 1)
        self.y_px = min(max(self.y_px + dy_px, 0), self.screen_px[1] - 1)
        if self._moves:
            self._write(t_s, "move", dx_px=dx_px, dy_px=dy_px)

    def scroll(self, steps: int, t_s: float) -> None:
        self._write(t_s, "scroll", steps=steps)

    def flush(self) -> None:
        self._out.flush()

    def close(self) -> None:
        self._pressed.release_all(self.key, self.button)
        self.flush()
