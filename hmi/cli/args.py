"""Argument types and option groups shared by the command families. Every number is checked
here, before any work, with a message that says what to give."""

from __future__ import annotations

import argparse
import math

from hmi.io.protocol import MAX_WISPS


def fraction(text: str) -> float:
    value = float(text)
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError("give a fraction from 0 up to (not including) 1, e.g. 0.02")
    return value


def positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError("give a number of seconds, e.g. 20") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError("give a positive, finite number of seconds, e.g. 20")
    return value


def local_gravity(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError("give local gravity in m/s^2, e.g. 9.81") from None
    if not 9.7 <= value <= 9.9:  # NaN fails too; Earth's surface spans 9.76-9.84
        raise argparse.ArgumentTypeError("give local gravity from 9.7 to 9.9 m/s^2 (9.81 when unsure)")
    return value


def sample_rate(text: str) -> float:
    from hmi.io.samples import MAX_RATE_HZ, MIN_RATE_HZ

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError("give a sample rate in Hz, e.g. 40") from None
    if not (math.isfinite(value) and MIN_RATE_HZ <= value <= MAX_RATE_HZ):
        raise argparse.ArgumentTypeError(f"give a sample rate from {MIN_RATE_HZ:g} to {MAX_RATE_HZ:g} Hz")
    return value


def wisp_count(text: str) -> int:
    value = int(text)
    if not 1 <= value <= MAX_WISPS:
        raise argparse.ArgumentTypeError(f"give 1 to {MAX_WISPS} (3 radio channels x 5 slots)")
    return value


def screen_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError("give WIDTHxHEIGHT in pixels, e.g. 1920x1080") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError("give a positive WIDTHxHEIGHT in pixels, e.g. 1920x1080")
    return w, h


def _whole(text: str, low: int, high: int, what: str, out_of_range: str) -> int:
    """A whole number from ``low`` to ``high``; the messages say what to give."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"give {what}") from None
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(out_of_range)
    return value


def take_count(text: str) -> int:
    return _whole(text, 1, 50, "a number of takes, e.g. 5", "give 1 to 50 takes per gesture (3 or more to train)")


def sensor_id(text: str) -> int:
    return _whole(text, 0, 254, "a sensor id, a whole number such as 1", "give a sensor id from 0 to 254")


def count_bits(text: str) -> int:
    return _whole(text, 8, 32, "the counts' width in bits, e.g. 16",
                  "give a width of 8 to 32 bits (a WISP's are 12, most MEMS chips' 16)")


def add_sensor_option(p: argparse.ArgumentParser, required: bool = False) -> None:
    """``--sensor ID``, the same in every command that reads a recording: which sensor's rows
    of a file that holds several (a ``sensor`` column, as ``hmi export`` writes)."""
    p.add_argument("--sensor", type=sensor_id, default=None, required=required, metavar="ID",
                   help="which sensor" + ("" if required else ", when the recording holds several "
                                          "(a sensor column, as hmi export writes)"))


def add_sim_options(p: argparse.ArgumentParser, default_wisps: int) -> None:
    """--wisps, --seed, --loss, --corrupt: the simulated base station's settings."""
    p.add_argument("--wisps", type=wisp_count, default=default_wisps, metavar="N",
                   help=f"how many simulated WISPs (1-{MAX_WISPS}; default {default_wisps})")
    p.add_argument("--seed", type=int, default=1,
                   help="seed of every random draw; the same seed gives the same bytes (default 1)")
    p.add_argument("--loss", type=fraction, default=0.0, metavar="P",
                   help="fraction of radio packets lost, e.g. 0.02 (default 0)")
    p.add_argument("--corrupt", type=fraction, default=0.0, metavar="P",
                   help="fraction of USB bytes corrupted, e.g. 0.01 (default 0)")
