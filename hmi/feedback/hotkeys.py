"""Global hotkeys (pause/resume, emergency stop), the user talking to wisp-hmi itself: pynput's listener
thread puts a command in a queue, the live loop takes it on its next tick.

Available where pynput can watch the keyboard: an X11 session, Windows, macOS. Where it
cannot (no display, Wayland without X), :func:`start_hotkeys` says so and returns None;
the pause gesture and Ctrl-C still work.
"""

from __future__ import annotations

import queue

from hmi.actions.keys import parse_combo


def pynput_combo(combo: str) -> str:
    """``ctrl+alt+p`` -> ``<ctrl>+<alt>+p`` (pynput's HotKey format)."""
    names = {"escape": "esc", "super": "cmd"}
    return "+".join(k if len(k) == 1 else f"<{names.get(k, k)}>" for k in parse_combo(combo))


class Hotkeys:
    """The global hotkey listener: its commands ('pause', 'stop') queue up until the live loop
    takes them."""

    def __init__(self, listener, commands: "queue.Queue[str]"):
        self._listener = listener
        self.commands = commands

    def take(self) -> list[str]:
        out = []
        while True:
            try:
                out.append(self.commands.get_nowait())
            except queue.Empty:
                return out

    def stop(self) -> None:
        self._listener.stop()
        self._listener.join(timeout=2.0)


def start_hotkeys(bindings: dict[str, str]) -> tuple[Hotkeys | None, str]:
    """``bindings``: command -> combo, e.g. {"pause": "ctrl+alt+p"}. Returns the running
    listener (or None) and a line saying what is available."""
    commands: queue.Queue[str] = queue.Queue()
    try:
        from pynput import keyboard
    except Exception as exc:  # noqa: BLE001 - pynput raises ImportError or its own errors
        return None, (f"global hotkeys are not available here ({str(exc).splitlines()[0]}); "
                      "use the pause gesture, or Ctrl-C to stop")
    mapping = {pynput_combo(combo): (lambda c=command: commands.put(c))
               for command, combo in bindings.items() if combo}
    listener = keyboard.GlobalHotKeys(mapping)
    listener.daemon = True
    listener.start()
    listener.wait()
    keys = ", ".join(f"{combo} {command}" for command, combo in bindings.items() if combo)
    return Hotkeys(listener, commands), f"hotkeys: {keys}"

