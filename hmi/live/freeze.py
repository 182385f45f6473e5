"""The pointer's gesture freeze, as a pure filter over the recogniser's windows.

While the recogniser sees a gesture coming (a window's probability of *not* rest at least
``freeze_probability``), the pointer stops, so that the gesture's own movement does not
drag it. When the gesture fires, the pointer goes back to where it was ``rewind_s`` before
the first window that saw it coming, and stays still ``settle_s`` (detection comes before
the end of the gesture: the rest of it must not drag a click being held). After a gesture
fired, the windows still hold it for a while: no new freeze until they are clear; a freeze
that no gesture ends is let go after ``max_freeze_s``.

Input: ``(t_s, p_rest)`` per window, in stream time, and the times gestures fired. No
clock, no pointer, no recogniser: :class:`GestureFreeze` is tested alone.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class FreezeSettings:
    """When the pointer freezes for a coming gesture, how far it rewinds, how long it settles."""

    freeze_probability: float = 0.35
    """The pointer stops while a window gives a gesture at least this probability."""
    rewind_s: float = 1.0
    """On a gesture, the pointer goes back to where it was this long before the first window
    that saw the gesture coming."""
    max_freeze_s: float = 2.5
    """A freeze that no gesture ends is let go after this long."""
    settle_s: float = 0.8
    """After a gesture fires, the pointer stays still this long."""


class GestureFreeze:
    """The freeze's state over the windows seen so far (see the module docstring)."""

    def __init__(self, settings: FreezeSettings = FreezeSettings()):
        self.settings = settings
        self._activity_since: float | None = None
        self._after_event = False
        self._settle_until = float("-inf")

    @property
    def coming_since_s(self) -> float | None:
        """Stream time of the first window of the gesture now coming (None: none is)."""
        return self._activity_since

    def windows(self, rest_probabilities: Iterable[tuple[float, float]]) -> None:
        """Feed the recogniser's windows: ``(t_s, p_rest)`` in time order."""
        s = self.settings
        for t, p_rest in rest_probabilities:
            busy = 1.0 - p_rest >= s.freeze_probability
            if not busy:
                self._activity_since, self._after_event = None, False
            elif self._activity_since is None and not self._after_event:
                self._activity_since = t
            if self._activity_since is not None and t - self._activity_since > s.max_freeze_s:
                self._activity_since, self._after_event = None, True

    def fired(self, t_s: float) -> float:
        """A gesture fired at ``t_s``: returns the stream time the pointer goes back to."""
        since = self._activity_since if self._activity_since is not None else t_s
        self._activity_since, self._after_event = None, True
        self._settle_until = t_s + self.settings.settle_s
        return since - self.settings.rewind_s

    def frozen(self, t_s: float) -> bool:
        """Whether the pointer stays still at ``t_s``."""
        return self._activity_since is not None or t_s < self._settle_until
