"""One job at a time in the background, for the workbench: a guided recording, a calibration
step, a range-of-motion session, a training child. Its lines (prompts, progress, results) are
kept for the page; it ends with a result or a one-line error; a running job can be cancelled
(``on_cancel`` hooks: end a child, stop a stream)."""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

from hmi.errors import HmiError, SessionCut


class JobRunner:
    """At most one job running; :meth:`status` is what the page shows."""

    def __init__(self, keep_lines: int = 400):
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.job: dict | None = None
        self.lines: deque[str] = deque(maxlen=keep_lines)
        self.cancelled = False
        self._on_cancel: list[Callable[[], None]] = []

    @property
    def busy(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self, kind: str, target: Callable, *args) -> dict:
        """Run ``target(*args)`` in a thread as the job ``kind``; refused while one runs."""
        with self._lock:
            if self.busy:
                raise HmiError(f"a {self.job['kind']} job runs: wait for it or cancel it")
            self.lines.clear()
            self.cancelled = False
            self._on_cancel = []
            self.job = {"kind": kind, "started_s": round(time.time(), 3), "result": None, "error": None}
            self._thread = threading.Thread(target=self._guarded, args=(target, *args), daemon=True,
                                            name=f"wisp-hmi {kind}")
            self._thread.start()
        return self.status()

    def _guarded(self, target: Callable, *args) -> None:
        job = self.job
        try:
            job["result"] = target(*args)
        except SessionCut as exc:  # what was kept, then why it stopped
            self.lines.extend(exc.kept)
            job["error"] = str(exc)
        except HmiError as exc:
            job["error"] = str(exc)
        except Exception as exc:  # noqa: BLE001 - shown on the page; the job ends
            job["error"] = f"{type(exc).__name__}: {exc}"
        finally:
            job["ended_s"] = round(time.time(), 3)

    def status(self) -> dict | None:
        with self._lock:  # never between a new job and its thread's start
            if self.job is None:
                return None
            return {**self.job, "running": self.busy, "lines": list(self.lines)[-40:]}

    def on_cancel(self, hook: Callable[[], None]) -> None:
        """Called by :meth:`cancel` (the running job registers how it is stopped)."""
        self._on_cancel.append(hook)

    def cancel(self) -> None:
        self.cancelled = True
        for hook in list(self._on_cancel):
            hook()

    def wait(self, timeout_s: float) -> None:
        if self._thread is not None:
            self._thread.join(timeout_s)


class LinesFile:
    """A text file (a console's, a backend's) whose lines go into a deque: a job's lines, a dry run's."""

    def __init__(self, lines: deque):
        self._lines = lines
        self._partial = ""

    def write(self, text: str) -> int:
        self._partial += text
        *done, self._partial = self._partial.split("\n")
        self._lines.extend(d for d in done if d.strip())
        return len(text)

    def flush(self) -> None:
        pass
