"""What `hmi train` says and checks around the fit: progress as lines (not a terminal), what to
expect from one or two takes, the numbers it is given, and the model checked on its own takes
before it is written."""

from __future__ import annotations

import argparse
import os

from hmi.errors import HmiError
from hmi.recognition.dataset import REST, GestureDataset, Take


class ProgressLines:
    """A progress callback printing a line at every tenth of the work (member, epoch, loss).
    ``plan(settings)``: the fit says which members it trains (a second fit may train others)."""

    def __init__(self, settings):
        self.settings, self.shown = settings, -1

    def plan(self, settings) -> None:
        self.settings, self.shown = settings, -1

    def __call__(self, done: int, total: int, loss: float) -> None:
        settings = self.settings
        tenth = 10 * done // total
        if tenth > self.shown:
            self.shown = tenth
            member, epoch = divmod(done - 1, settings.max_epochs)
            if member < settings.members:
                print(f"training: {10 * tenth:3d} % (member {member + 1} of {settings.members}, "
                      f"epoch {epoch + 1}), loss {loss:.3f}", flush=True)
            else:
                k = done - settings.members * settings.max_epochs
                print(f"training: {10 * tenth:3d} % (random-convolution member {k} of "
                      f"{settings.rocket_members}), loss {loss:.3f}", flush=True)


FEW_TAKES = 3
"""Below this many takes of a gesture the model is trained, with what to expect said."""


def at_least_one(text: str) -> int:
    """An argument of ``hmi train``: a whole number of 1 or more (ensemble members, epochs)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError("give a whole number, e.g. 2") from None
    if value < 1:
        raise argparse.ArgumentTypeError("give 1 or more")
    return value


def few_takes_advice(data) -> list[str]:
    """What to expect from a gesture with one or two takes (the model is still trained: a
    person who tires quickly may manage no more today). A stream's labelled performances count
    as takes; the figures quoted are those of the real sets like the data: continuous (streams or
    rest recordings: ActRecTut's) or isolated takes (the digits, the earable's and three archive
    sets', bench_digits.py / bench_earable.py / bench_archive.py; the range, as a person may be
    like the weakest of them)."""
    gestures = [g for g in data.gestures if g != REST]
    if not gestures:
        raise HmiError(f"{data.folder} has no gesture takes (only {REST}): record takes of at "
                       "least one gesture (DATASET/<gesture>/<take>.csv)")
    counts = data.performances()
    few = {g: n for g, n in counts.items() if 0 < n < FEW_TAKES}
    if not few:
        return []
    names = ", ".join(f"{g} ({n})" for g, n in few.items())
    continuous = bool(data.streams) or any(t.label == REST for t in data.takes)
    seen = ("on the shared ActRecTut arm-gesture streams, event F1 for its two people 0.94 and 0.88 with "
            "one take, 0.98 and 0.92 with two, 0.99 and 0.97 with five" if continuous else
            "on five real sets' later takes, isolated: 0.55-1.00 with one take (the digits 0.73, a "
            "one-axis hand-held controller 0.55), 0.78-1.00 with two, 0.77-1.00 with five")
    return [f"few takes: {names}. With one or two takes the model has seen little of how this "
            "person's movement varies: expect more misses and more confusions for these gestures "
            f"than with three to five ({seen}; benchmarks/README.md); record more takes when the "
            "person can, and train again"]


def stream_gestures(data: GestureDataset) -> list[Take]:
    """Each labelled gesture of the dataset's streams as a take: its span and 0.25 s either side."""
    out = []
    for stream in data.streams:
        rec = stream.recording
        for start, end, label in stream.events:
            piece = rec.between(start - 0.25, end + 0.25, f"{rec.path} at {start:.1f} s")
            if len(piece.t_s) >= 4:
                out.append(Take(label, piece))
    return out


def export_checked(model, labels, spec, x, summary, out: str, settings, data) -> list[str]:
    """Export to a file beside ``out``, check that the model finds at least half of its own
    gestures (its gesture takes, and the streams' labelled gestures: a dataset may be streams
    alone), and only then put it (and its card) in place; otherwise nothing is written."""
    from hmi.recognition.evaluation import evaluate_takes
    from hmi.recognition.onnx_model import GestureModel
    from training.export import export_model

    folder = os.path.dirname(os.path.abspath(out))
    tmp = os.path.join(folder, f".{os.path.basename(out)}.{os.getpid()}.partial.onnx")
    card, tmp_card = os.path.splitext(out)[0] + ".md", os.path.splitext(tmp)[0] + ".md"
    try:
        lines = export_model(model, labels, spec, x, summary, tmp, settings, title=out)
        own = GestureDataset(data.folder, takes=[t for t in data.takes if t.label != REST] + stream_gestures(data))
        found = evaluate_takes(GestureModel(tmp), own).get("accuracy", 0.0) if own.takes else 0.0
        if found < 0.5:
            raise HmiError(f"the trained model finds only {found:.0%} of its own gestures, so it "
                           "was not written: the takes are too alike or too few; record each gesture "
                           "more distinctly (3-5 takes), with rest takes, and train again")
        os.replace(tmp, out)
        os.replace(tmp_card, card)
    finally:
        for leftover in (tmp, tmp_card):
            if os.path.exists(leftover):
                os.remove(leftover)
    return [line.replace(tmp, out).replace(tmp_card, card) for line in lines] + [
        f"the model finds {found:.0%} of its own gestures ({len(own.takes)}: the takes and the streams' labelled ones)",
        *look_alikes(summary.get("left_out")), *repeats_without_rates(summary, spec)]


def repeats_without_rates(summary: dict, spec) -> list[str]:
    """What ``hmi train`` says of a model that re-arms for repeats without a rate channel: it has
    no motion to re-arm on, so a gesture done again and again is a new event only where the
    probability dips between performances, which it seldom does (the figures: benchmarks/README.md,
    the earable streams' section)."""
    if not summary.get("repeats") or spec.integrate:
        return []
    return ["repeats without a gyroscope: a gesture done again and again is told apart by the motion of "
            "the rate channels (gyro_*), which this data has not, so the model re-arms only where its "
            "probability dips between performances and misses many of them (the shared earable streams, "
            "two takes, validation event F1: 0.84 with the accelerometer alone against 0.95 with the "
            "gyroscope); record with the gyroscope if the sensor has one, and train again"]


def look_alikes(said: dict | None) -> list[str]:
    """What ``hmi train`` says of the takes left out one at a time (training.templates.left_out):
    which gestures the model's part fitted as MiniRocket takes for each other, and what to do."""
    if not said:
        return []
    from training.templates import left_out_described

    todo = ("; record those gestures more distinctly (bigger, or another movement), or more takes of them, "
            "and train again" if said["confused"] else "")
    return [left_out_described(said) + todo]
