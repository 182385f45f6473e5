"""``hmi ui``: the workbench, a local web app for therapists, caregivers and users
(docs/workbench.md)."""

from __future__ import annotations

from hmi.cli.args import screen_size


def add_parsers(sub) -> None:
    p = sub.add_parser("ui", help="the workbench: a local web page to see the sensors, record and "
                       "train gestures, and edit profiles safely",
                       description="Starts the workbench on 127.0.0.1 and opens it in the browser. "
                       "The first line printed is its address with a fresh token; only a browser "
                       "with that token can use it. Ctrl-C stops it (a change on trial reverts, "
                       "everything held is released).")
    p.add_argument("--user", default="default", help="whose profiles, recordings and models")
    p.add_argument("--port", type=_port, default=None,
                   help="the port (default 8765, or the next free one)")
    p.add_argument("--no-browser", action="store_true", help="print the address, do not open a browser")
    p.add_argument("--screen", type=screen_size, default=(1920, 1080), metavar="WxH",
                   help="the screen the pointer must reach (default 1920x1080)")
    p.add_argument("--trial-seconds", type=_trial, default=30.0, metavar="S",
                   help="how long a changed profile runs on trial before it reverts (default 30)")


def _bounded(convert, low, high, what: str):
    """An argparse type: ``convert(text)`` between ``low`` and ``high``, else a message naming
    ``what`` was expected."""
    import argparse

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text}: give {what} between {low:g} and {high:g}")
        return value
    return parse


_port = _bounded(int, 1, 65535, "a port number")
_trial = _bounded(float, 1.0, 600.0, "a number of seconds")


def ui(args, _console) -> int:
    from hmi.app.data_home import user_paths
    from hmi.app.workbench import Workbench
    from hmi.web.server import serve

    user_paths(args.user)  # the name is checked before anything starts
    bench = Workbench(args.user, screen_px=args.screen, trial_s=args.trial_seconds)
    return serve(bench, port=args.port, open_browser=not args.no_browser)


JOBS = {"ui": ui}
