"""Export to ONNX with the wisp-hmi contract, a parity check, and a model card beside."""

from __future__ import annotations

import json
import os
import platform
import tempfile
import time

import numpy as np
import torch

from hmi import __version__
from hmi.errors import HmiError
from hmi.files import atomic_write
from hmi.recognition.onnx_model import FORMAT, VERSION
from hmi.recognition.postprocess import SAME_GESTURE_FRACTION
from training.examples import longer_than_window
from training.rocket import MergedMembers
from training.templates import TemplateBlend

PARITY_TOLERANCE = 1e-4
RECOMMENDED_THRESHOLD = 0.7
ROCKET_THRESHOLD = 0.95
"""For a model of one random-convolution member alone (its head trained without label smoothing,
``TrainSettings.rocket_label_smoothing``): chosen on ActRecTut's validation parts
(benchmarks/README.md)."""
ROCKET_ENSEMBLE_THRESHOLD = 0.9
"""For a model of two or more of them (their probabilities averaged: less sure than one, right or
wrong; training.members.ROCKET_MEMBERS): on the same validation parts (18 runs) two members gave
0.973 / 0.970 / 0.965 / 0.958 / 0.943 with 16 / 12 / 7 / 3 / 0 false positives at 0.85 / 0.875 /
0.9 / 0.925 / 0.95, one member 0.947 with 7 at its 0.95: 0.9, the best with no more."""
RECOMMENDED_POSTPROCESS = {"consensus": [2, 3], "release": 0.3, "refractory_s": 0.6,
                           "same_gesture_gap_durations": SAME_GESTURE_FRACTION}
"""Measured on benchmarks/bench_streams.py (several simulated users, held-out sessions); the
threshold also on the validation parts of the real streams (bench_actrectut.py prints ours at
0.5-0.9 there: 0.5 finds more and triggers falsely about twice as often; benchmarks/README.md).
``same_gesture_gap_durations`` (no event of a gesture within 0.8 of its duration after the last
one of it, added 2026-12-17) on ActRecTut's validation parts (both people, 1-3 takes, seeds 0-2,
18 runs): false positives 16 -> 13 (0.5: 14; 1.0 and 1.2: 13), F1 0.938 -> 0.939, no run worse;
no change on the earable streams' (re-arming waits as long already)."""
REARM_DIP_LOG_ODDS = 0.7
"""For a model trained for repeats (``TrainSettings.repeats``): a dip and a rise of this much in
log-odds re-arm a gesture that is still on (hmi.recognition.postprocess.Hysteresis). On the earable
streams' validation parts (6 sessions, 2 and 3 takes, seeds 0 and 1: the mean of the four runs'
pooled F1) 0.3 / 0.5 / 0.6 / 0.7 / 0.8 / 0.9 / 1.0 / 1.5 gave 0.826 / 0.861 / 0.867 / 0.868 /
0.863 / 0.854 / 0.838 / 0.692, against 0.851 for the dip of 0.05 in probability used before
(itself chosen there of 0.05-0.2): better in each of the four runs, misses 791 -> 619 and false
positives 526 -> 571 in all."""
REARM_PAUSE = {"pause": 0.4, "move": 0.6, "after_s": 0.7}
"""For a model trained for repeats, with rate channels: re-arming on a pause in the motion instead
of the dip (hmi.recognition.postprocess.PauseRearm) — below 0.4 of the last performance's peak
motion, then over 0.6 of it, the label still winning 0.7 s into that movement. On the earable
streams' validation parts (6 sessions, 2 takes, seeds 0 and 1, a /tmp replay of the windows;
benchmarks/README.md) pooled F1 0.858 with the dip against 0.910-0.948 for pause 0.3-0.6, move
0.6, after 0.6-0.8 s (0.947 here), false positives 295 -> 32, misses 350 -> 201."""


def recommended_threshold(summary: dict) -> float:
    """ROCKET_THRESHOLD when the one member is a random-convolution member, ROCKET_ENSEMBLE_THRESHOLD
    when every one of several is, else RECOMMENDED_THRESHOLD."""
    kinds = [m.get("kind", "cnn") for m in summary.get("members", [])]
    if set(kinds) != {"rocket"}:
        return RECOMMENDED_THRESHOLD
    return ROCKET_THRESHOLD if len(kinds) == 1 else ROCKET_ENSEMBLE_THRESHOLD


def export_model(model, labels, spec, x_train, summary, out: str, settings, title: str | None = None) -> list[str]:
    """``title``: the file name the card gives the model (``out`` may be a file put in place later)."""
    import onnx
    import onnxruntime as ort

    contract = {
        "format": FORMAT, "version": VERSION, "labels": labels, "features": spec.to_dict(),
        "normalization": {"mean": model.members[0].mean.flatten().tolist(),
                          "std": model.members[0].std.flatten().tolist(), "applied": "inside"},
        "window_s": spec.fixed_s or settings.window_s, "hop_s": settings.hop_s,
        "thresholds": {lab: recommended_threshold(summary) for lab in labels if lab != "rest"},
        "postprocess": {**RECOMMENDED_POSTPROCESS,
                        **({"rearm_dip": REARM_DIP_LOG_ODDS, "rearm_dip_units": "log-odds", "rearm_pause": REARM_PAUSE}
                           if summary.get("repeats") else {"rearm_dip": 0.0})},
        "durations_s": summary.get("durations_s", {}),
        "templates": getattr(model, "card", None),
        "training": summary,
        "versions": {"wisp-hmi": __version__, "torch": torch.__version__, "onnx": onnx.__version__,
                     "python": platform.python_version()},
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    folder = os.path.dirname(os.path.abspath(out))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".onnx", dir=folder)
    os.close(fd)
    try:
        dummy = torch.from_numpy(x_train[:1])
        merged = MergedMembers.of(model)  # checked against the model itself below
        # random-convolution members and the templates' warping are exported unfolded: their dense
        # weights and the templates laid out by diagonal stay products of small factors or gathers
        # of constants in the file (a third of the size, and 8 KB of indices instead of a 1.4 MB
        # layout); onnxruntime folds them when it loads the model
        folded = merged is None and not any(isinstance(m, (MergedMembers, TemplateBlend)) for m in model.modules())
        torch.onnx.export(merged or model, dummy, tmp, input_names=["features"], output_names=["probabilities"],
                          dynamic_axes={"features": {0: "n"}, "probabilities": {0: "n"}},
                          opset_version=17, dynamo=False, do_constant_folding=folded)
        proto = onnx.load(tmp)
        entry = proto.metadata_props.add()
        entry.key, entry.value = "wisp_hmi", json.dumps(contract)
        onnx.save(proto, tmp)
        session = ort.InferenceSession(tmp, providers=["CPUExecutionProvider"])
        batch = x_train[: min(64, len(x_train))]
        with torch.no_grad():
            expected = model(torch.from_numpy(batch)).numpy()
        got = session.run(None, {"features": batch})[0]
        diff = float(np.abs(expected - got).max())
        if diff > PARITY_TOLERANCE:
            raise HmiError(f"the exported model differs from the trained one by {diff:.2e} "
                           f"(more than {PARITY_TOLERANCE:g}): not written; report this with "
                           "the dataset")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    card = os.path.splitext(out)[0] + ".md"
    atomic_write(card, [model_card(title or out, contract, diff)])
    size_kb = os.path.getsize(out) / 1024
    return [f"{len(labels) - 1} gestures ({', '.join(labels[:-1])}) + rest; train accuracy "
            f"{summary['train_accuracy']:.3f}; {summary['seconds']} s",
            f"wrote {out} ({size_kb:.0f} KB; torch vs onnxruntime max difference {diff:.1e}) "
            f"and its model card {card}"]


def model_card(path: str, contract: dict, parity: float) -> str:
    t = contract["training"]
    f = contract["features"]
    return "\n".join([
        f"# Gesture model {os.path.basename(path)}", "",
        f"- labels: {', '.join(contract['labels'])} (rest is 'no gesture')",
        f"- input channels: {', '.join(f['channels'])}; derived: running integral of "
        f"{', '.join(f['integrate']) or 'none'}; window mean removed from {', '.join(f['centre']) or 'none'}",
        (f"- recorded at {t['recorded_rate_hz']:g} Hz (median over the takes and streams), run at "
         if t.get("recorded_rate_hz") else "- ") + f"{f['rate_hz']:g} Hz, "
        + (f"fixed windows of {f['fixed_s']:g} s at {f['length']} points"
           if f.get("fixed_s") else f"trimmed to the movement, stretched to {f['length']} points")
        + f"; stream windows of {contract['window_s']:g} s every {contract['hop_s']:g} s",
        *_long_gestures(t.get("durations_s", {}), f.get("fixed_s", 0.0), t.get("settings", {}).get("crop_hop_s", 0)),
        f"- trained on {t['takes']} takes and {t['streams']} streams ({t['examples']} examples, "
        f"{t['null_examples']} of them null); rest recordings given: {t['had_rest_recordings']}",
        *_own_pieces(t.get("pieces_as_gesture")),
        *_left_out(t.get("left_out")),
        *_self_training(t.get("self_training")),
        f"- ensemble of {_members(t['members'])}; train accuracy {t['train_accuracy']:.3f}; "
        f"{t['seconds']} s to train",
        *_templates(contract.get("templates")),
        f"- recommended thresholds: {contract['thresholds']}; post-processing "
        f"{contract['postprocess']}",
        f"- parity torch vs onnxruntime: {parity:.1e}",
        f"- versions: {contract['versions']}; made {contract['date']}", "",
        "Limits: trained for one person; gestures far from the recorded takes (much bigger, "
        "in another posture, another sensor site) are not covered. Evaluate on your own "
        "streams with `hmi evaluate` before relying on it.", ""])


def _long_gestures(durations_s: dict[str, float], window_s: float, crop_hop_s: float) -> list[str]:
    """The card's line for the gestures a fixed window does not hold whole (told by a part)."""
    long = longer_than_window(durations_s, window_s)
    if not long:
        return []
    how = (f"trained on the windows sliding over each performance, {crop_hop_s:g} s apart" if crop_hop_s
           else "trained on each performance's middle")
    named = ", ".join(f"{lab} {durations_s[lab]:.1f} s" for lab in long)
    return [f"- longer than the window (median durations): {named}; told by the part a window holds, {how}"]


def _own_pieces(left_out: dict[str, int] | None) -> list[str]:
    """The card's line for the pieces of takes not used as 'no gesture' (training.templates.own_pieces)."""
    if not left_out:
        return []
    named = ", ".join(f"{lab} {n}" for lab, n in left_out.items())
    return [f"- not used as 'no gesture': pieces of takes that the whole-window members took for the gesture "
            f"itself ({named}): a steady movement, whose every part is the movement"]


def _left_out(said: dict | None) -> list[str]:
    """The card's line for the gesture takes left out one at a time (training.templates.left_out)."""
    if not said:
        return []
    from training.templates import left_out_described

    return [f"- {left_out_described(said)}"]


def _self_training(said: dict | None) -> list[str]:
    """The card's line for what self-training added (training.selftrain), if it ran."""
    if not said:
        return []
    from training.selftrain import described

    return [f"- self-trained: {described(said)}, and trained again with them (DATASET/unlabelled/; counted "
            "among the takes above)"]


def _templates(m: dict | None) -> list[str]:
    if not m:
        return []
    read = (f"the takes as recorded over {m['padded_s']:.2g} s, zeros after a shorter one (how long it lasts kept)"
            if m.get("padded_s") else "the takes as they are")
    plain = (f"; {m['plain_members']} of them fitted as MiniRocket is, on {read} with a ridge "
             f"head, {m['plain_share']:.2g} of the members' say" if m.get("plain_members") else "")
    rockets = (f" and {m['rocket_members']} random-convolution members on the whole window "
               f"({m['rocket_share']:.2g} of its share{plain})" if m.get("rocket_members") else "")
    weighed = m.get("left_out_named")
    if weighed and rockets:
        named = ", ".join(f"{part} {a:.2f}" for part, a in weighed.items())
        rockets += (f", shares weighed for this person by how each part named the {m['left_out_takes']} gesture "
                    f"takes left out one at a time ({named})")
    identity = (f"; {m['identity']:g} of the CNNs' say for the gestures goes by the whole window's choice among "
                "them (rest stays the CNNs')" if m.get("identity") else "")
    return [f"- blended with {m['count']} of the takes as templates (the first {m['per_gesture']} of each "
            f"gesture, matched by time warping at {m['points']} points){rockets}: {m['weight']:g} of the "
            f"probabilities, for the gestures only{identity}"]


def _members(history: list[dict]) -> str:
    cnn = sum(m.get("kind", "cnn") == "cnn" for m in history)
    rocket = len(history) - cnn
    parts = [f"{cnn} CNN{'s' if cnn != 1 else ''}"] if cnn else []
    if rocket:
        parts.append(f"{rocket} random-convolution member{'s' if rocket != 1 else ''} "
                     "(MiniRocket's kernels, a trained head)")
    return ", ".join(parts)
