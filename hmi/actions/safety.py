"""The safety layer between the action engine and a backend: it knows everything that is
held down and releases it; it limits how many presses go out per second.

Every press goes through :meth:`SafeOutput.press` and is remembered until released.
:meth:`release_all` lets go of everything (pause, mode change, dropout, low battery,
profile reload, exit, SIGTERM, crash all end there); :meth:`tick` lets go of anything held
longer than ``max_hold_s``. Releases are never rate-limited and always attempted, each
one, even when a backend call fails. Times are stream times (the sensor clock), so a
replay behaves exactly as the live run did.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from hmi.actions.events import Event, EventKind
from hmi.output.backend import OutputBackend
from hmi.profiles.sections import SAFETY


@dataclass(frozen=True)
class SafetySettings:
    """The safety layer's limits: the longest a key may be held, and the most input events per
    second."""

    max_hold_s: float = SAFETY.max_hold_s
    max_events_per_s: float = SAFETY.max_events_per_s


class SafeOutput:
    """Every press goes through here and is remembered until it is released; ``release_all`` and
    ``close`` release whatever is held (with the reason reported), ``max_hold_s`` and
    ``max_events_per_s`` are enforced."""

    def __init__(self, backend: OutputBackend, settings: SafetySettings,
                 report: Callable[[Event], None]):
        self.backend = backend
        self.settings = settings
        self._report = report
        self.held: dict[tuple[str, str], float] = {}
        """(kind, name) -> stream time it went down; kind is 'key' or 'button'."""
        self._recent: deque[float] = deque()

    def _allowed(self, t_s: float, what: str) -> bool:
        while self._recent and self._recent[0] <= t_s - 1.0:
            self._recent.popleft()
        if len(self._recent) >= self.settings.max_events_per_s:
            self._report(Event(EventKind.REJECTED, t_s, what=what,
                               why=f"rate limit ({self.settings.max_events_per_s:g} per second)"))
            return False
        self._recent.append(t_s)
        return True

    def press(self, kind: str, name: str, t_s: float, counted: bool = True) -> bool:
        """Press a key or button; False when the rate limit refused it (nothing is held).
        An action's later presses (a chord's second key, text's next letter) pass
        ``counted=False``: the limit is on actions, not on the keys inside one."""
        if (kind, name) in self.held:
            return True
        if counted and not self._allowed(t_s, f"{kind} {name}"):
            return False
        self.held[(kind, name)] = t_s
        (self.backend.key if kind == "key" else self.backend.button)(name, True, t_s)
        return True

    def _send_release(self, kind: str, name: str, t_s: float) -> None:
        (self.backend.key if kind == "key" else self.backend.button)(name, False, t_s)

    def release(self, kind: str, name: str, t_s: float) -> None:
        """Let go of one key or button. It stays tracked until the backend has taken the
        release: if the backend raises, :meth:`release_all` and :meth:`close` try again."""
        if (kind, name) not in self.held:
            return
        self._send_release(kind, name, t_s)
        self.held.pop((kind, name), None)

    def is_held(self, kind: str, name: str) -> bool:
        return (kind, name) in self.held

    def scroll(self, steps: int, t_s: float) -> bool:
        if not self._allowed(t_s, f"scroll {steps}"):
            return False
        self.backend.scroll(steps, t_s)
        return True

    def move(self, dx_px: int, dy_px: int, t_s: float) -> None:
        if dx_px or dy_px:
            self.backend.move(dx_px, dy_px, t_s)

    def release_all(self, reason: str, t_s: float) -> list[str]:
        """Let go of everything held, newest first; returns what was released.

        Every release is tried, each one, whatever the others do: a backend that raises
        leaves its key tracked (reported, and tried again at the next release_all or at
        close); an interrupt (a second Ctrl-C) is held back until every release was tried,
        then raised. The first error is raised after all were tried."""
        released, failed, first_error, interrupt = [], [], None, None
        for (kind, name) in reversed(list(self.held)):
            try:
                self._send_release(kind, name, t_s)
            except Exception as exc:  # noqa: BLE001 - try every release, raise the first
                first_error = first_error or exc
                failed.append(f"{kind} {name}")
                continue
            except BaseException as exc:  # KeyboardInterrupt, SystemExit: finish first
                interrupt = interrupt or exc
                try:
                    self._send_release(kind, name, t_s)
                except BaseException:  # noqa: BLE001 - it stays tracked, tried again
                    failed.append(f"{kind} {name}")
                    continue
            self.held.pop((kind, name), None)
            released.append(f"{kind} {name}")
        try:
            self.backend.flush()
        except Exception as exc:  # noqa: BLE001
            first_error = first_error or exc
        except BaseException as exc:
            interrupt = interrupt or exc
        if released:
            self._report(Event(EventKind.SAFETY, t_s, what="released " + ", ".join(released),
                               why=reason))
        if failed:
            self._report(Event(EventKind.SAFETY, t_s, what="could not release " + ", ".join(failed),
                               why=f"{reason}; the output refused ({first_error}): tried again at exit"))
        if interrupt is not None:
            raise interrupt
        if first_error is not None:
            raise first_error
        return released

    def tick(self, t_s: float) -> None:
        """Release whatever has been held longer than max_hold_s."""
        for (kind, name), since in list(self.held.items()):
            if t_s - since > self.settings.max_hold_s:
                self.release(kind, name, t_s)
                self._report(Event(EventKind.SAFETY, t_s, what=f"released {kind} {name}",
                                   why=f"held longer than max_hold_s ({self.settings.max_hold_s:g} s)"))

    def close(self, reason: str, t_s: float, attempts: int = 3) -> list[str]:
        """The end: release everything (a failed release is tried up to ``attempts`` times),
        then close the backend, which lets go of anything it still has down. Returns what
        could not be released (reported as a safety event); interrupts are held back until
        the backend was closed."""
        error, interrupt = None, None
        for _ in range(attempts):
            try:
                self.release_all(reason, t_s)
                error = None
                break
            except Exception as exc:  # noqa: BLE001 - retried
                error = exc
            except BaseException as exc:
                interrupt = interrupt or exc
        stuck = [f"{kind} {name}" for kind, name in self.held]
        try:
            self.backend.close()
        except BaseException as exc:  # noqa: BLE001 - reported below, interrupts re-raised
            if not isinstance(exc, Exception):
                interrupt = interrupt or exc
            error = error or exc
        if stuck:
            self._report(Event(EventKind.SAFETY, t_s, what="still held at exit: " + ", ".join(stuck),
                               why=f"the output refused to release ({error}); its close was asked "
                               "to let go"))
        if interrupt is not None:
            raise interrupt
        return stuck
