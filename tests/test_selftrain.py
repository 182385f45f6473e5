"""Self-training on recordings of ordinary use (training/selftrain.py, DATASET/unlabelled/): what
a recording gives (known answers), the folder read and checked, and ``hmi train`` adapting a
model to a simulated user's unlabelled session (simulated)."""

import subprocess
import sys

import numpy as np
import pytest

from hmi.recognition.dataset import GestureDataset, Recording, load_dataset
from hmi.recognition.features import RecognitionError
from hmi.recognition.postprocess import GestureEvent
from training.selftrain import REST_CLEAR_S, REST_EVERY_S, find, found_in


def test_a_detection_gives_its_window_as_a_take_and_quiet_windows_away_from_it_give_rest():
    t = np.arange(0, 60, 0.02)
    rec = Recording("day.csv", t, np.zeros((len(t), 2)), ("a", "b"))
    times = np.round(np.arange(2.5, 60, 0.1), 2)
    probs = np.tile([0.05, 0.05, 0.9], (len(times), 1))  # nod, shake, rest
    probs[(times >= 18) & (times <= 21)] = [0.98, 0.01, 0.01]
    probs[(times >= 39) & (times <= 41)] = [0.1, 0.5, 0.4]  # a movement the model is unsure of: not rest
    found = found_in(rec, times, probs, [GestureEvent(20.0, "nod", 0.98)], ["nod", "shake", "rest"], 2.5)
    assert [take.label for take in found.gestures] == ["nod"]
    take = found.gestures[0].recording
    assert take.t_s[0] == 0 and abs(take.t_s[-1] - 2.5) < 0.03  # the live window that decided: 17.5-20 s
    assert np.allclose(t[(t >= 17.5) & (t <= 20.0)], take.t_s + 17.5)
    assert len(rec.between(70.0, 80.0, "after its end").t_s) == 0  # nothing there: an empty piece, no error
    ends = np.array([float(r.recording.path.split(" at ")[1].split("-")[1].split(" ")[0]) for r in found.rest])
    assert {r.label for r in found.rest} == {"rest"} and len(ends) == 26
    assert np.all(np.abs(ends - 20.0) > REST_CLEAR_S)
    assert not np.any((ends >= 39) & (ends <= 41))
    assert np.all(np.diff(ends) >= REST_EVERY_S - 1e-9)
    assert ends[0] == 2.5 and abs(found.minutes - 60 / 60) < 0.01
    assert found.summary(1) == {"recordings": 1, "minutes": 1.0, "gesture_takes": {"nod": 1}, "rest_windows": 26}


def test_the_unlabelled_folder_is_read_as_recordings_and_checked(tmp_path):
    (tmp_path / "nod").mkdir()
    (tmp_path / "nod" / "a.csv").write_text("t_s,gyro_x_dps\n0,0\n0.1,5\n0.2,0\n")
    (tmp_path / "unlabelled").mkdir()
    (tmp_path / "unlabelled" / "day.csv").write_text("t_s,gyro_x_dps\n0,0\n0.1,1\n0.2,0\n")
    data = load_dataset(str(tmp_path), min_takes=1)
    assert data.gestures == ["nod"] and len(data.unlabelled) == 1  # not a gesture called "unlabelled"
    assert data.unlabelled[0].channels == ("gyro_x_dps",) and len(data.recordings) == 1
    (tmp_path / "unlabelled" / "bad.csv").write_text("t_s,gyro_x_dps\n0,0\n0.1,x\n")
    with pytest.raises(RecognitionError, match="bad.csv"):
        load_dataset(str(tmp_path), min_takes=1)


@pytest.fixture(scope="module")
def raw_counts(tmp_path_factory):
    """A simulated user's first session as a labelled stream and their second as ordinary use, with
    the columns renamed as channels of unknown kind (the random-convolution member: quick)."""
    from training.simulated_dataset import write_dataset

    src = tmp_path_factory.mktemp("sim") / "ds"
    write_dataset(str(src), seed=3, gestures=("nod", "shake", "tilt"), takes=1, rest_takes=1, streams=2,
                  stream_s=90.0)
    root = tmp_path_factory.mktemp("raw")
    (root / "streams").mkdir()
    (root / "unlabelled").mkdir()

    def copy(name, to):
        lines = (src / "streams" / f"{name}.csv").read_text().splitlines()
        header = ["t_s"] + [f"adc{k}" for k in range(len(lines[0].split(",")) - 1)]
        to.write_text("\n".join([",".join(header)] + lines[1:]) + "\n")

    copy("stream00", root / "streams" / "s.csv")
    (root / "streams" / "s.labels.csv").write_text((src / "streams" / "stream00.labels.csv").read_text())
    copy("stream01", root / "unlabelled" / "day.csv")
    truth = [line.split(",") for line in (src / "streams" / "stream01.labels.csv").read_text().splitlines()[1:]]
    return root, [(float(a), float(b), lab) for a, b, lab in truth]


def _train(root, out, *more):
    return subprocess.run([sys.executable, "-m", "hmi", "train", "--data", str(root), "--out", str(out),
                           "--seed", "1", *more], capture_output=True, text=True, timeout=600)


def test_hmi_train_adapts_to_ordinary_use_and_says_what_it_found(raw_counts, tmp_path):
    root, truth = raw_counts
    plain = _train(root, tmp_path / "plain.onnx")
    assert plain.returncode == 0, plain.stderr
    assert "self-training" not in plain.stdout and "self-trained" not in (tmp_path / "plain.md").read_text()
    assert "unlabelled/ holds 1 recording(s) of ordinary use, not used: --self-train adapts" in plain.stdout
    # what the first model finds in the unlabelled session is mostly the gestures done there (simulated)
    found = find(str(tmp_path / "plain.onnx"), GestureDataset("d", unlabelled=load_dataset(str(root)).unlabelled), 1)
    ends = [float(g.recording.path.split(" at ")[1].split("-")[1].split(" ")[0]) for g in found.gestures]
    right = sum(any(lab == g.label and a <= end <= b + 1.0 for a, b, lab in truth)
                for g, end in zip(found.gestures, ends))
    assert len(found.gestures) >= len(truth) // 2 and right >= 0.8 * len(found.gestures)
    adapted = _train(root, tmp_path / "adapted.onnx", "--self-train")
    assert adapted.returncode == 0, adapted.stderr
    line = next(x for x in adapted.stdout.splitlines() if x.startswith("self-training:"))
    import re

    said = sum(int(n) for n in re.findall(r"(\d+) (?:nod|shake|tilt)", line))
    assert abs(said - len(found.gestures)) <= max(2, 0.1 * len(found.gestures))  # the same first model
    assert "rest windows in 1 unlabelled recording (1.5 min); training again with them" in line
    assert adapted.stdout.count("training: 100 %") == 2  # both fits report their progress
    card = (tmp_path / "adapted.md").read_text()
    assert "- self-trained: the first model found" in card and "DATASET/unlabelled/" in card


def test_an_unlabelled_recording_without_the_models_channels_is_refused_and_nothing_written(raw_counts, tmp_path):
    import shutil

    root, _ = raw_counts
    copy = tmp_path / "ds"
    shutil.copytree(root, copy)
    day = copy / "unlabelled" / "day.csv"
    lines = day.read_text().splitlines()
    day.write_text("\n".join([",".join(["t_s", "other"])] + [",".join(r.split(",")[:2]) for r in lines[1:]]) + "\n")
    proc = _train(copy, tmp_path / "m.onnx", "--self-train")
    assert proc.returncode == 2
    assert "day.csv lacks the channel(s)" in proc.stderr and "hmi train:" in proc.stderr
    assert "training:" not in proc.stdout  # refused before any training
    assert not list(tmp_path.glob("m.*")) and not list(tmp_path.glob(".m.*"))
    shutil.rmtree(copy / "unlabelled")
    proc = _train(copy, tmp_path / "m.onnx", "--self-train")
    assert proc.returncode == 2 and "--self-train: " in proc.stderr and "holds no recordings" in proc.stderr


def test_what_hours_of_use_give_is_capped_and_spread_evenly():
    from hmi.recognition.dataset import Take
    from training.selftrain import MOST_PER_GESTURE, _spread, _spread_by_label

    takes = [Take("nod" if i % 4 else "shake", Recording(f"r{i}", np.arange(3) / 50.0, np.zeros((3, 1)), ("a",)))
             for i in range(200)]  # 150 nods and 50 shakes, in time order
    kept = _spread_by_label(takes, MOST_PER_GESTURE)
    assert sum(t.label == "nod" for t in kept) == MOST_PER_GESTURE == sum(t.label == "shake" for t in kept)
    order = [int(t.recording.path[1:]) for t in kept]
    assert order == sorted(order) and order[0] == 0 and order[-1] == 199  # time order, first to last
    few = takes[:5]
    assert _spread_by_label(few, 30) == few and _spread(few, 3) == [few[0], few[2], few[4]]
