"""``hmi run`` (the live pipeline on a profile) and ``hmi demo`` (the same on the embedded
default: simulated user, bundled model, default profile)."""

from __future__ import annotations

import sys

from rich.console import Console

from hmi.cli.args import add_sim_options, positive_seconds, screen_size
from hmi.io.devices import DEVICE_KINDS
from hmi.output.choose import NAMES


def add_parsers(sub) -> None:
    p = sub.add_parser("run", help="the live pipeline: sensors -> gestures and pointer -> "
                       "keyboard and mouse", description="Reads the source, calibrates, fuses, "
                       "recognises and acts as the profile says (docs/actions.md). Starts "
                       "paused until the neutral pose is captured (hold still for a second). "
                       "Editing the profile while it runs reloads it; an invalid edit is "
                       "refused and the running profile stays in force.")
    p.add_argument("--profile", required=True, metavar="PROFILE",
                   help="a profile file, or a name in the user's profiles folder or profiles/")
    p.add_argument("--source", "--port", dest="source", default=None, metavar="URL",
                   help="the base station (/dev/ttyUSB0, COM3, a pyserial URL), a game controller "
                   "(hid:KIND, hid:VID:PID, hid:?serial=S), replay:LOG or sim: (docs/sensors.md); default: "
                   "the source the profile's [[sensors]] name")
    p.add_argument("--output", choices=NAMES, default=None,
                   help="uinput, x11, pynput or dry-run (default: $WISP_HMI_OUTPUT, else "
                   "automatic)")
    p.add_argument("--user", default="default", help="whose calibrations, ROM and model")
    p.add_argument("--seconds", type=positive_seconds, default=None, help="stop after this long")
    p.add_argument("--events", metavar="FILE", default=None,
                   help="also write the event stream as JSON lines (or [feedback] events_file)")
    p.add_argument("--screen", type=screen_size, default=(1920, 1080), metavar="WxH",
                   help="screen size for dry-run and uinput (default 1920x1080)")
    p.add_argument("--fast", action="store_true", help="replay as fast as possible")
    p.add_argument("--no-hotkeys", action="store_true", help="do not listen for global hotkeys")

    p = sub.add_parser("demo", help="see it work: a simulated user drives keyboard and mouse",
                       description="A simulated user wears a WISP on the head (and others "
                       "stream beside it) on a simulated base station read by the real "
                       "reader; the bundled model and the default profile turn head motion "
                       "into pointer motion and nods, tilts, circles and shakes into clicks, "
                       "Enter (confirmed by a nod) and pause. Prints what it recognises and "
                       "what it does; the output is dry-run unless --output says otherwise.")
    add_sim_options(p, default_wisps=3)
    p.add_argument("--seconds", type=positive_seconds, default=None, help="stop after this long")
    p.add_argument("--output", choices=NAMES, default=None,
                   help="default: x11 where a display is set (the pointer really moves), else "
                   "dry-run, which prints the actions")
    p.add_argument("--record", metavar="LOG", default=None, help="also record the sensor stream")
    p.add_argument("--actions", metavar="FILE", default=None,
                   help="write the dry-run output (every op, moves included) to FILE")
    p.add_argument("--force", action="store_true", help="replace the --actions FILE if it exists")
    p.add_argument("--profile", default="head-mouse", metavar="PROFILE",
                   help="another profile for the demo user (default head-mouse)")
    p.add_argument("--device", choices=DEVICE_KINDS, default=None,
                   help="the user wears a simulated game controller of this kind instead of a "
                   "WISP (read through the hid: source, docs/sensors.md)")


def demo(args, console: Console) -> int:
    import os

    from hmi.app.demo import run_demo_live
    from hmi.files import check_output

    if args.actions:
        check_output(args.actions, force=args.force)
    output = args.output or ("x11" if os.environ.get("DISPLAY") else "dry-run")
    if output != "dry-run":
        console.print(f"the demo acts on this desktop ({output}): the pointer moves and "
                      "clicks; Ctrl-C stops, --output dry-run only prints", markup=False)
    events = run_demo_live(seconds=args.seconds, n_wisps=args.wisps, seed=args.seed,
                           output_name=output, record_path=args.record,
                           actions_path=args.actions, console=console,
                           profile=args.profile, packet_loss=args.loss,
                           byte_error_rate=args.corrupt, device=args.device)
    console.print(_summary(events), markup=False, highlight=False)
    return 0


def run(args, console: Console) -> int:
    from hmi.app.live_session import resolve_profile, run_live
    from hmi.app.profile_check import check_profile
    from hmi.app.sources import open_source
    from hmi.feedback.events import EventStream, describe, json_lines_sink
    from hmi.output.choose import choose_name, open_output
    from hmi.profiles import schema

    path = resolve_profile(args.profile, args.user)
    profile = schema.load(path)
    args.source = source_of(profile, args.source, path)
    check = check_profile(profile, user=args.user, simulated=args.source.startswith("sim:"))
    name = choose_name(args.output)
    status = Console(stderr=True, soft_wrap=True) if name == "dry-run" else console
    backend = open_output(name, screen_px=args.screen)
    events = EventStream([lambda e: status.print(describe(e), markup=False, highlight=False)])
    files = []
    events_path = args.events or check.events_path
    if events_path:
        files.append(open(events_path, "a", encoding="utf-8"))
        events.add_sink(json_lines_sink(files[-1]))
    if profile["feedback"]["sound"]:
        from hmi.feedback.events import bell_sink

        events.add_sink(bell_sink(sys.stderr))
    try:
        source = open_source(args.source, realtime=not args.fast)
        run_live(profile_path=path, source=source, backend=backend, user=args.user,
                 console=status, events=events, seconds=args.seconds,
                 hotkeys=not args.no_hotkeys)
    finally:
        for f in files:
            f.close()
    status.print(_summary(events), markup=False, highlight=False)
    return 0


def source_of(profile: dict, given: str | None, path: str) -> str:
    """The run's source: --source, else the one the profile's [[sensors]] name (a ``hid:`` URL
    gets the entry's id as its sensor id)."""
    from hmi.errors import HmiError

    if given:
        return given
    named = {(s["source"], s["id"]) for s in profile["sensors"] if s["source"]}
    urls = {url for url, _ in named}
    if not urls:
        raise HmiError(f"{path} names no source in [[sensors]]: give --source URL (hmi devices "
                       "lists what is connected), or set source in the profile")
    if len(urls) > 1:
        raise HmiError(f"{path} names {len(urls)} sources ({', '.join(sorted(urls))}); one run "
                       "reads one source for now: give --source URL")
    url, sid = next(iter(named))
    if url.startswith("hid:") and "sensor=" not in url:
        url += ("&" if "?" in url else "?") + f"sensor={sid}"
    return url


def _summary(events) -> str:
    import numpy as np

    c = events.counts
    lat = events.latencies_ms
    text = (f"{c['recognised']} gestures recognised, {c['action']} actions, {c['rejected']} "
            f"rejected, {c['safety']} safety releases")
    if lat:
        text += f"; action latency p50 {np.percentile(lat, 50):.1f} ms, p99 {np.percentile(lat, 99):.1f} ms"
    return text


JOBS = {"run": run, "demo": demo}
