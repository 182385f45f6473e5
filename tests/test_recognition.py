"""The gesture trainer and recogniser: dataset checks, training, ONNX export with its
contract, the runtime's refusals, post-processing filters, recognition in a stream."""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from hmi.cli import main
from hmi.recognition.dataset import Recording, load_dataset
from hmi.recognition.features import FeatureSpec, RecognitionError, default_spec, window_features
from hmi.recognition.onnx_model import GestureModel
from hmi.recognition.postprocess import Consensus, Decision, Hysteresis, PostProcessor, Refractory

GESTURES = ("nod", "shake", "tilt")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    from training.simulated_dataset import write_dataset

    folder = tmp_path_factory.mktemp("gestures") / "ds"
    write_dataset(str(folder), seed=3, gestures=GESTURES, takes=5, rest_takes=3, streams=1,
                  stream_s=60.0)
    return folder


@pytest.fixture(scope="module")
def model_path(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("model") / "m.onnx"
    proc = subprocess.run([sys.executable, "-m", "hmi", "train", "--data", str(dataset), "--out",
                           str(out), "--members", "1", "--epochs", "60", "--seed", "1"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "wrote" in proc.stdout and "max difference" in proc.stdout
    assert "training:   0 %" in proc.stdout and proc.stdout.count("training:") >= 3  # not a terminal: lines
    assert "the model finds" in proc.stdout
    return out


def test_dataset_format_is_read_and_checked(dataset, tmp_path):
    data = load_dataset(str(dataset))
    assert data.gestures == sorted(GESTURES)
    assert len(data.takes) == 3 * 5 + 3 and len(data.streams) == 1 and data.streams[0].events
    assert data.channels[:3] == ["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]
    empty = tmp_path / "bad"
    (empty / "wave").mkdir(parents=True)
    with pytest.raises(RecognitionError, match="'wave' has no takes"):
        load_dataset(str(empty))
    few = tmp_path / "few"
    (few / "nod").mkdir(parents=True)
    for k in range(2):
        (few / "nod" / f"t{k}.csv").write_text((dataset / "nod" / "take00.csv").read_text())
    with pytest.raises(RecognitionError, match=r"too few takes for nod \(2\)"):
        load_dataset(str(few))
    bad = tmp_path / "nan"
    (bad / "nod").mkdir(parents=True)
    lines = (dataset / "nod" / "take00.csv").read_text().splitlines()
    lines[5] = lines[5].replace(lines[5].split(",")[2], "nan", 1)
    for k in range(3):
        (bad / "nod" / f"t{k}.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(RecognitionError, match="line 6.*NaN"):
        load_dataset(str(bad))


def test_features_trim_and_stretch_to_one_layout():
    spec = FeatureSpec(("gyro_x_dps", "acc_x_mps2"), rate_hz=50.0, length=32,
                       integrate=("gyro_x_dps",), centre=("acc_x_mps2",))
    t = np.arange(0, 4, 0.02)
    gyro = np.where((t > 1.5) & (t < 2.5), 100 * np.sin(np.pi * (t - 1.5)), 0.0)
    x = np.column_stack([gyro, 9.81 + 0 * t])
    f = window_features(x, spec)
    assert f.shape == (3, 32) and f.dtype == np.float32
    assert spec.feature_names == ("gyro_x_dps", "acc_x_mps2", "integral(gyro_x_dps)")
    assert abs(f[1]).max() < 1e-6  # gravity removed
    assert f[2, -1] == pytest.approx(np.trapezoid(gyro, t), rel=0.05)  # the integral is the angle
    assert f[0, 0] < 20 and f[0].max() > 90  # trimmed close to the movement


def test_a_window_is_resampled_as_np_interp_resamples_each_channel_and_centred_channel_by_channel():
    """The features resample and centre every channel at once (a live window's time): the same
    values as np.interp a channel at a time and each channel's own mean taken off."""
    from hmi.recognition.features import _points

    rng = np.random.default_rng(3)
    for samples in (4, 5, 53, 64, 97):
        for points in (32, 53, 64):
            x = rng.normal(0, 300, (samples, 7))
            at, base = np.linspace(0, samples - 1, points), np.arange(samples)
            want = np.stack([np.interp(at, base, x[:, i]) for i in range(7)])
            np.testing.assert_allclose(_points(x, points), want, rtol=0, atol=1e-9)
    spec = FeatureSpec(("a", "b", "c"), rate_hz=50.0, length=40, centre=("a", "c"), fixed_s=0.8)
    x = np.column_stack([2048 + rng.normal(0, 30, 40), 100 + rng.normal(0, 5, 40), rng.normal(-7, 2, 40)])
    f = window_features(x, spec)
    np.testing.assert_allclose(f[[0, 2]].mean(1), 0, atol=1e-3)  # each centred channel on its own mean
    np.testing.assert_allclose(f[1], x[:, 1], rtol=1e-6)  # the other as it was (40 samples, 40 points)


def test_training_writes_a_model_with_its_contract_and_card(model_path):
    model = GestureModel(str(model_path))
    assert model.labels == sorted(GESTURES) + ["rest"]
    assert model.spec.channels == ("gyro_x_dps", "gyro_y_dps", "gyro_z_dps", "acc_x_mps2",
                                   "acc_y_mps2", "acc_z_mps2")
    assert model.contract["versions"]["wisp-hmi"] and model.contract["training"]["takes"] == 18
    assert model_path.stat().st_size < 200 * 1024
    card = model_path.with_suffix(".md").read_text()
    assert "parity torch vs onnxruntime" in card and "Limits" in card
    assert card.startswith(f"# Gesture model {model_path.name}\n")  # its own name, not the file it was written as
    assert "recorded at 40 Hz" in card  # the data's real rate beside the model's
    from training.export import _members
    assert f"ensemble of {_members(model.contract['training']['members'])};" in card
    probs = model.predict(np.zeros((2, len(model.spec.feature_names), model.spec.length), np.float32))
    np.testing.assert_allclose(probs.sum(1), 1.0, atol=1e-5)


def test_evaluate_and_recognize_commands(model_path, dataset, tmp_path, capsys):
    assert main(["evaluate", "--model", str(model_path), "--data", str(dataset), "--plots",
                 str(tmp_path / "plots")]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("accuracy", "event_f1", "false_triggers_per_hour", "latency_p50_s"):
        assert key in result
    assert result["accuracy"] > 0.8
    assert result["rest_recordings_s"] > 20  # the rest and activity recordings are run through too
    assert (tmp_path / "plots" / "confusion.png").exists()
    assert (tmp_path / "plots" / "per_class.png").exists()
    assert (tmp_path / "plots" / "streams.png").exists()
    assert len(result["latencies_s"]) == round(result["event_recall"] * result["events_true"])
    # where it fails: the takes it gets wrong with their files, the stream's timeline
    wrong = result["wrong_takes"]
    assert len(wrong) == round((1 - result["accuracy"]) * sum(c["takes"] for c in result["per_class"].values()))
    assert all(w["label"] != w["predicted"] and w["file"].endswith(".csv") for w in wrong)
    (row,) = result["timeline"]
    assert row["stream"] == "stream00" and len(row["gestures"]) == result["events_true"]
    assert sum(d[3] for d in row["detections"]) == len(result["latencies_s"])  # the hits
    assert len(row["detections"]) == result["detections"]
    kinds = [d[4] for d in row["detections"] if not d[3]]  # each false positive sorted by where it falls
    assert {k: kinds.count(k) for k in result["false_positives"]} == result["false_positives"]
    assert sum(result["false_positives"].values()) == result["detections"] - len(result["latencies_s"])
    # the unlabelled rate: that kind and the rest recordings' detections, over the same hours
    unlabelled = result["false_positives"]["unlabelled"] + result["rest_recordings_false_triggers"]
    every = sum(result["false_positives"].values()) + result["rest_recordings_false_triggers"]
    assert result["unlabelled_false_triggers_per_hour"] * every == pytest.approx(
        result["false_triggers_per_hour"] * unlabelled)
    assert (tmp_path / "plots" / "timeline.png").exists()
    stream = dataset / "streams" / "stream00.csv"
    out = tmp_path / "events.csv"
    assert main(["recognize", "--model", str(model_path), "--input", str(stream), "--out", str(out)]) == 0
    rows = out.read_text().splitlines()
    assert rows[0] == "t_s,label,confidence"
    labels = (dataset / "streams" / "stream00.labels.csv").read_text().splitlines()[1:]
    truth = [(float(a), float(b), lab) for a, b, lab in (r.split(",") for r in labels)]
    hits = 0
    for row in rows[1:]:
        t, lab, conf = row.split(",")
        assert 0 <= float(conf) <= 1
        hits += any(a <= float(t) <= b + 1.0 and lab == L for a, b, L in truth)
    assert hits >= len(truth) // 2  # most gestures found in the stream


def test_runtime_refuses_mismatches(model_path, tmp_path, capsys):
    stream = tmp_path / "s.csv"
    stream.write_text("t_s,acc_x_mps2\n" + "".join(f"{k * 0.025:.3f},0\n" for k in range(200)))
    code = main(["recognize", "--model", str(model_path), "--input", str(stream), "--out",
                 str(tmp_path / "e.csv")])
    assert code == 2 and "lacks the channel(s) gyro_x_dps" in capsys.readouterr().err
    assert not (tmp_path / "e.csv").exists()
    import onnx
    from onnx import TensorProto, helper

    graph = helper.make_graph([helper.make_node("Identity", ["x"], ["y"])], "g",
                              [helper.make_tensor_value_info("x", TensorProto.FLOAT, [None, 9, 64])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [None, 9, 64])])
    plain = tmp_path / "plain.onnx"
    # the exporter's opset (onnx's newest default can be one onnxruntime does not load yet)
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), str(plain))
    with pytest.raises(RecognitionError, match="no wisp-hmi contract"):
        GestureModel(str(plain))
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(RecognitionError, match="not a readable ONNX model"):
        GestureModel(str(tmp_path / "junk.onnx"))


def test_training_bad_input_leaves_no_model(tmp_path):
    (tmp_path / "ds" / "nod").mkdir(parents=True)
    out = tmp_path / "m.onnx"
    proc = subprocess.run([sys.executable, "-m", "hmi", "train", "--data", str(tmp_path / "ds"),
                           "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "has no takes" in proc.stderr
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["ds"]


def test_default_channels_prefer_rate_and_specific_force():
    spec = default_spec(["acc_x_mps2", "acc_y_mps2", "acc_z_mps2", "gyro_x_dps", "gyro_y_dps",
                         "gyro_z_dps", "mag_x_norm"])
    assert spec.integrate == ("gyro_x_dps", "gyro_y_dps", "gyro_z_dps")
    assert spec.centre == ("acc_x_mps2", "acc_y_mps2", "acc_z_mps2")
    assert "mag_x_norm" not in spec.channels


def test_axes_named_plainly_are_taken_for_a_gyroscope_and_an_accelerometer_in_any_unit():
    # a phone's or an earable's export (gyroscope_x in rad/s), a WISP's raw counts (gyro_x)
    spec = default_spec(["accelerometer_x", "accelerometer_y", "accelerometer_z", "gyroscope_x", "gyroscope_y",
                         "gyroscope_z", "mag_x_uT"])
    assert spec.integrate == ("gyroscope_x", "gyroscope_y", "gyroscope_z")
    assert spec.channels == (*spec.integrate, "accelerometer_x", "accelerometer_y", "accelerometer_z")
    assert spec.centre == spec.channels  # no recordings show their zero: each window's mean comes off
    names = ("gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z")
    rng = np.random.default_rng(5)
    moving = rng.normal(0, 1, (400, 6)) * [0.5, 0.5, 0.5, 2, 2, 2] + [0.02, -0.01, 0.03, 0.3, 9.8, 0.1]
    at_zero = default_spec(list(names), [Recording("r", np.arange(400) / 50.0, moving, names)])
    assert at_zero.integrate == names[:3] and at_zero.centre == names[3:]  # rad/s, read as calibrated rates are
    counts = default_spec(list(names), [Recording("r", np.arange(400) / 50.0, moving * 40 + 2048, names)])
    assert counts.integrate == names[:3] and counts.centre == names  # 12-bit counts at mid-scale
    both = default_spec(["acc_x", "gyro_x", "acc_x_mps2", "gyro_x_dps"])  # hmi record writes both
    assert both.channels == ("gyro_x_dps", "acc_x_mps2") and both.centre == ("acc_x_mps2",)
    assert not default_spec(["hand_acc_x", "hand_gyro_x"]).integrate  # not plain axes: unknown kind


def test_channels_given_by_name_are_all_used_and_read_for_what_they_are():
    from hmi.recognition.features import spec_for_channels

    spec = spec_for_channels(["gyro_x", "acc_x", "mag_x"])  # hmi train --channels gyro_x acc_x mag_x
    assert spec.channels == ("gyro_x", "acc_x", "mag_x") and spec.integrate == ("gyro_x",)
    assert spec.centre == ("gyro_x", "acc_x", "mag_x")  # the magnetometer as a channel of unknown kind
    calibrated = spec_for_channels(["gyro_x_dps", "mag_x_norm"])
    assert calibrated.channels == ("gyro_x_dps", "mag_x_norm") and calibrated.centre == ("mag_x_norm",)
    assert spec_for_channels(["hand_gyro_x"]) == default_spec(["hand_gyro_x"])


def test_hmi_train_reads_plainly_named_columns_as_a_gyroscope_and_an_accelerometer(dataset, tmp_path):
    import shutil

    plain = tmp_path / "plain"
    shutil.copytree(dataset, plain)
    for path in plain.rglob("*.csv"):
        if not path.name.endswith(".labels.csv"):  # a logger's export: no units in the names
            lines = path.read_text().split("\n")
            lines[0] = lines[0].replace("_dps", "").replace("_mps2", "")
            path.write_text("\n".join(lines))
    out = tmp_path / "m.onnx"
    proc = subprocess.run([sys.executable, "-m", "hmi", "train", "--data", str(plain), "--out", str(out),
                           "--members", "1", "--epochs", "40"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    spec = GestureModel(str(out)).spec
    assert spec.channels == ("gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z")
    assert spec.integrate == spec.channels[:3] and spec.centre == spec.channels[3:]  # the simulator's rates sit at zero
    assert "running integral of gyro_x, gyro_y, gyro_z" in out.with_suffix(".md").read_text()


def test_a_rate_channel_at_mid_scale_is_trimmed_and_integrated_as_one_at_zero():
    spec = default_spec(["gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"])
    t = np.arange(200) / 50.0
    x = np.zeros((200, 6))
    x[80:120, 0] = 40.0 * np.sin(np.pi * (t[80:120] - t[80]) / 0.8)  # a 0.8-s turn amid stillness
    x[80:120, 3] = 5.0 * np.sin(2 * np.pi * (t[80:120] - t[80]) / 0.8)
    raw = x + [2048.0, 2010.0, 2080.0, 1500.0, 1600.0, 2600.0]  # 12-bit counts sit at mid-scale
    assert np.allclose(window_features(raw, spec), window_features(x, spec), atol=1e-3)
    assert np.allclose(window_features(raw, replace(spec, fixed_s=3.0)), window_features(x, replace(spec, fixed_s=3.0)),
                       atol=1e-3)


def test_post_processing_filters():
    c = Consensus(2, 3)
    assert c(Decision(0.0, "nod", 0.9)).label == "rest"
    assert c(Decision(0.1, "nod", 0.8)).label == "nod"
    h = Hysteresis(release=0.3)
    assert h(Decision(0.2, "nod", 0.8), {"nod": 0.8}) is not None
    assert h(Decision(0.3, "rest", 0.4), {"nod": 0.4}) is None  # still the same gesture
    assert h(Decision(0.4, "rest", 0.9), {"nod": 0.1}) is None  # released
    assert h(Decision(0.5, "nod", 0.8), {"nod": 0.8}) is not None  # a new one
    r = Refractory(0.6)
    from hmi.recognition.postprocess import GestureEvent

    assert r(GestureEvent(1.0, "nod", 0.9)) is not None
    assert r(GestureEvent(1.3, "tilt", 0.9)) is None
    assert r(GestureEvent(1.7, "tilt", 0.9)) is not None
    post = PostProcessor(["nod", "rest"], {"nod": 0.6})
    probs = [np.array([0.9, 0.1])] * 6 + [np.array([0.1, 0.9])] * 6 + [np.array([0.95, 0.05])] * 3
    events = [e for k, p in enumerate(probs) if (e := post(k * 0.1, p))]
    assert [round(e.t_s, 1) for e in events] == [0.1, 1.3]


def test_leave_one_take_out_cross_validation(dataset, tmp_path):
    from dataclasses import replace

    from hmi.recognition.evaluation import plot_cross_validation
    from training.crossval import cross_validate
    from training.train import TrainSettings

    result = cross_validate(load_dataset(str(dataset)),
                            replace(TrainSettings(seed=2), members=1, max_epochs=60))
    assert result["folds"] == 5 and len(result["per_fold"]) == 5
    assert 0.0 <= result["accuracy"] <= 1.0
    assert result["accuracy"] > 0.6  # far above chance (1/3) with a short training
    assert plot_cross_validation(result, str(tmp_path)) == str(tmp_path / "cross_validation.png")
    assert (tmp_path / "cross_validation.png").stat().st_size > 1000


def test_guided_recording_session_writes_a_dataset(tmp_path, capsys):
    folder = tmp_path / "ds"
    assert main(["record-gestures", "--simulate", "--fast", "--auto", "--sensor", "2",
                 "--gestures", "nod,shake", "--takes", "3", "--data", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "nod take 1:" in out and "kept" in out
    data = load_dataset(str(folder))
    assert data.gestures == ["nod", "shake"] and len([t for t in data.takes if t.label == "nod"]) == 3
    assert len([t for t in data.takes if t.label == "rest"]) == 2  # rest and activity
    assert data.channels == ["acc_x_mps2", "acc_y_mps2", "acc_z_mps2", "gyro_x_dps", "gyro_y_dps",
                             "gyro_z_dps"]


def test_take_quality_checks():
    from hmi.recognition.recording_session import (
        consistency_checks,
        movement_checks,
        prompt_at,
        schedule,
    )

    t = np.arange(0, 3, 0.025)
    still = np.random.default_rng(0).normal(0, 0.3, (len(t), 3))
    assert any("too little movement" in p for p in movement_checks(t, still))
    blip = still.copy()
    blip[40:44, 0] = 80.0
    assert any("too short" in p for p in movement_checks(t, blip))
    fast = still.copy()
    fast[40:80, 2] = 499.0
    assert any("clipped" in p for p in movement_checks(t, fast))
    good = still.copy()
    good[20:100, 1] = 60 * np.sin(np.linspace(0, np.pi, 80))
    assert movement_checks(t, good) == []
    a, b = np.zeros((2, 8)), np.ones((2, 8))
    feats = {"nod": [a, a + 0.01, a - 0.01, b], "shake": [b + 0.02, b - 0.02, b + 0.01]}
    checks = consistency_checks(feats)
    assert checks[("nod", 0)] == []
    assert "inconsistent with the other takes of this gesture" in checks[("nod", 3)]
    assert "too similar to shake" in checks[("nod", 3)]
    slots = schedule(["nod"], 2)
    assert prompt_at(slots, 0.5).startswith("get ready: nod now (take 1)")
    assert prompt_at(slots, slots[0].start_s + 0.1).startswith("nod now (take 1)")


def test_fixed_windows_pad_and_cut_around_the_movement():
    from dataclasses import replace

    spec = replace(FeatureSpec(("gyro_x_dps",), rate_hz=50.0, length=150, integrate=("gyro_x_dps",)),
                   fixed_s=3.0)
    for n, at in ((60, 10), (400, 300), (150, 20)):
        x = np.zeros((n, 1))
        x[at:at + 20, 0] = 50.0
        f = window_features(x, spec)
        assert f.shape == (2, 150)
        assert f[1, -1] == pytest.approx(20.0, rel=0.02)  # the whole movement is kept (1000 / 50)
        if n != 150:  # padded or cut: the movement sits in the middle
            assert 60 <= np.flatnonzero(f[0])[0] <= 70
        else:  # a live-sized window is used as it is, not re-centred
            assert np.flatnonzero(f[0])[0] == 20


def test_continuous_data_gets_fixed_windows_sized_for_the_user(tmp_path):
    from dataclasses import replace

    from hmi.simulator.gestures import SimulatedUser
    from training.simulated_dataset import write_dataset
    from training.train import TrainSettings, plan_windows

    slow = tmp_path / "slow"
    write_dataset(str(slow), seed=4, gestures=("circle", "flick"), takes=3, rest_takes=1,
                  streams=0, user=SimulatedUser(amplitude=0.8, speed=0.5, tremor_deg=0.3))
    data = load_dataset(str(slow))
    spec = default_spec(data.channels)
    roomy = plan_windows(data, spec, TrainSettings(window_max_s=8.0))
    assert roomy.fixed_s >= 4.5  # a 3.6-s circle needs more than the 3-s minimum
    assert roomy.length == round(roomy.fixed_s * 64 / 3)
    planned = plan_windows(data, spec, TrainSettings())
    assert planned.fixed_s == TrainSettings.window_max_s == 3.5  # but no window is longer than this
    assert planned.length == round(3.5 * 64 / 3)
    takes_only = type(data)(data.folder, takes=[t for t in data.takes if t.label != "rest"])
    # isolated takes: trimmed, the whole window beside for the templates (none asked: as it was)
    longest_s = max(t.recording.t_s[-1] - t.recording.t_s[0] for t in takes_only.takes)
    assert plan_windows(takes_only, spec, TrainSettings()) == replace(spec, whole=True, padded_s=longest_s)
    assert plan_windows(takes_only, spec, TrainSettings(whole_plain=0)) == replace(spec, whole=True)
    assert plan_windows(takes_only, spec, TrainSettings(template_weight=0.0)) == spec


def test_a_take_performed_over_activity_adds_its_rates():
    from dataclasses import replace

    from training.examples import mixed_examples

    spec = replace(FeatureSpec(("gyro_x_dps", "gyro_z_dps"), rate_hz=50.0, length=150,
                               integrate=("gyro_x_dps", "gyro_z_dps")), fixed_s=3.0)
    take = np.zeros((100, 2))
    take[40:60, 0] = 40.0  # 16 degrees about x
    background = np.column_stack([np.zeros(300), np.full(300, 5.0)])  # a slow turn about z
    feats, labels = mixed_examples([("nod", take)], [background], spec,
                                   np.random.default_rng(0), 3, 3.0)
    assert labels == ["nod"] * 3
    for f in feats:
        assert f[2, -1] == pytest.approx(16.0, rel=0.02)  # the take's own angle
        assert f[3, -1] == pytest.approx(15.0, rel=0.02)  # and the turn it was performed over


def test_a_take_performed_slower_or_quicker_keeps_its_path():
    from dataclasses import replace

    from training.examples import mixed_examples

    spec = replace(FeatureSpec(("gyro_x_dps",), rate_hz=50.0, length=150, integrate=("gyro_x_dps",)),
                   fixed_s=3.0)
    take = np.zeros((120, 1))
    take[40:80, 0] = 40.0 * np.hanning(40)  # 15.6 degrees in 0.8 s
    feats, labels = mixed_examples([("nod", take)], [np.zeros((300, 1))], spec,
                                   np.random.default_rng(0), 40, 3.0, speed=2.0)

    path = np.cumsum(take[:, 0]) / 50.0

    def rise(angle):  # samples from a tenth to nine tenths of the way
        return int(((angle > 0.1 * path[-1]) & (angle < 0.9 * path[-1])).sum())

    recorded = rise(path)
    rises = [rise(f[1]) for f in feats]
    assert min(rises) < 0.7 * recorded and max(rises) > 1.4 * recorded  # quicker and slower
    assert all(0.45 * recorded <= r <= 2.1 * recorded for r in rises)
    for f in feats:
        assert f[1, -1] == pytest.approx(path[-1], rel=0.01)  # the same turn every time
    same = mixed_examples([("nod", take)], [np.zeros((300, 1))], spec, np.random.default_rng(0), 5, 3.0)[0]
    assert {rise(f[1]) for f in same} == {recorded}  # speed 1: as recorded


def test_the_model_recommends_its_post_processing(model_path):
    model = GestureModel(str(model_path))
    post = PostProcessor.for_model(model)
    assert model.contract["postprocess"]["consensus"] == [2, 3]
    assert post.consensus.k == 2 and post.consensus._recent.maxlen == 3
    assert set(post.threshold.thresholds) == {0.7, 0.5}  # 0.7 per gesture; rest never fires
    assert post.gap.fraction == 0.8 and post.gap.durations_s == model.contract["durations_s"]


def test_a_gesture_cut_mid_swing_at_the_window_end_is_not_yet_the_gesture():
    from dataclasses import replace

    from training.examples import _mid_swing_cut, mixed_examples

    spec = replace(FeatureSpec(("gyro_z_dps",), rate_hz=50.0, length=150, integrate=("gyro_z_dps",)),
                   fixed_s=3.0)
    t = np.arange(0, 2.0, 0.02)
    take = np.zeros((len(t) + 80, 1))
    take[40:40 + len(t), 0] = 60 * np.sin(2 * np.pi * 1.5 * t / 2.0) * np.sin(np.pi * t / 2.0)
    rng = np.random.default_rng(1)
    speed = np.abs(take[:, 0])
    for _ in range(20):
        cut = _mid_swing_cut(take, spec, rng)
        assert 40 + 0.25 * len(t) <= cut <= 40 + 0.75 * len(t) and speed[cut] > 0.4 * speed.max()
    background = np.zeros((300, 1))
    feats, labels = mixed_examples([("shake", take)], [background], spec, rng, 10, 3.0,
                                   prefix_share=1.0)
    assert labels == ["rest"] * 10
    for f in feats:  # the cut gesture ends the window, still moving
        assert abs(f[0, -1]) > 0.4 * 60 * 0.5


def test_training_checks_its_outputs_and_numbers_before_any_work(tmp_path, dataset):
    def train(*extra):
        return subprocess.run([sys.executable, "-m", "hmi", "train", "--data", str(dataset), *extra],
                              capture_output=True, text=True, timeout=120)

    proc = train("--out", str(tmp_path / "nowhere" / "m.onnx"))
    assert proc.returncode == 2 and "no folder" in proc.stderr and "create it first" in proc.stderr
    existing = tmp_path / "m.onnx"
    existing.write_bytes(b"keep me")
    proc = train("--out", str(existing))
    assert proc.returncode == 2 and "exists already" in proc.stderr and "--force" in proc.stderr
    assert existing.read_bytes() == b"keep me"
    for bad in (("--members", "0"), ("--epochs", "0"), ("--epochs", "x")):
        proc = train("--out", str(tmp_path / "n.onnx"), *bad)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "n.onnx").exists()


@pytest.mark.parametrize("block", [1, 2, 7, 400])
def test_the_live_grid_resamples_each_sample_once_as_a_whole_recording_would(block):
    from hmi.recognition.recognizer import UniformGrid

    rng = np.random.default_rng(9)
    t = np.cumsum(rng.uniform(0.02, 0.03, 600))  # an irregular 40-Hz-ish stream
    x = np.column_stack([np.sin(3 * t), rng.normal(0, 1, len(t))])
    grid = UniformGrid(50.0, 2)
    for a in range(0, len(t), block):
        grid.add(t[a:a + block], x[a:a + block])
        grid.forget_before(t[min(a + block, len(t)) - 1] - 4.0)
    end = t[-1] - 0.013
    w = grid.window(end, 175)
    times = t[0] + (np.floor((end - t[0]) * 50 + 1e-6) - np.arange(174, -1, -1)) / 50
    want = np.column_stack([np.interp(times, t, x[:, i]) for i in range(2)])
    np.testing.assert_allclose(w, want, atol=1e-12)
    assert grid.window(t[0] + 4.0, 175) is None  # forgotten (4 s kept)
    # a long silence starts the grid afresh: no window reaches across it
    grid.add(t[-1:] + 2.0, x[-1:])
    assert grid.window(t[-1] + 2.0, 175) is None


def test_the_recogniser_sees_the_same_windows_whatever_the_block_size(model_path, dataset):
    from hmi.recognition.dataset import load_dataset
    from hmi.recognition.onnx_model import GestureModel
    from hmi.recognition.recognizer import recognize_recording

    model = GestureModel(str(model_path))
    rec = load_dataset(str(dataset)).streams[0].recording
    runs = [recognize_recording(model, rec.t_s, rec.x, list(rec.channels), "s", block_s=b)
            for b in (5.0, 0.05)]
    (big_events, big), (small_events, small) = runs
    assert len(big.window_times) > 500
    np.testing.assert_allclose(big.window_times, small.window_times)
    np.testing.assert_allclose(np.array(big.probabilities), np.array(small.probabilities), atol=1e-5)
    assert [(e.t_s, e.label) for e in big_events] == [(e.t_s, e.label) for e in small_events]


def test_an_evaluation_session_has_noise_of_its_own():
    """Issue 13: the k-th recording of an evaluation session used to reuse the noise of the k-th
    training recording (the run counter restarted at 0)."""
    from hmi.simulator.motion import Rest
    from training.simulated_dataset import SimulatedRecorder

    train, again, held_out = SimulatedRecorder(1), SimulatedRecorder(1), SimulatedRecorder(1, session=1)
    a, b, c = (r.record(Rest(), 2.0)[1] for r in (train, again, held_out))
    np.testing.assert_array_equal(a, b)  # the same session again: the same recording
    assert np.abs(a - c).max() > 0  # another session: other noise


def test_match_events_known_answer():
    """Issue 13: the matching `hmi evaluate` uses, on a hand-made answer: a detection counts for
    a gesture of its label from its start to 1 s after its end, the first one only."""
    from types import SimpleNamespace as Ev

    from hmi.recognition.evaluation import false_positive_kinds, match_events

    truth = [(1.0, 2.0, "nod"), (5.0, 6.0, "shake"), (9.0, 10.0, "nod")]
    events = [Ev(t_s=2.5, label="nod"),    # hit: within 1 s after the end
              Ev(t_s=2.8, label="nod"),    # the same gesture again: a false positive
              Ev(t_s=5.5, label="nod"),    # wrong label inside the shake: a false positive
              Ev(t_s=11.2, label="nod"),   # 1.2 s after the second nod's end: too late, false
              Ev(t_s=0.9, label="nod")]    # before its start: false
    hits, false, misses, latencies = match_events(events, truth)
    assert (hits, false, misses) == (1, 4, 2)
    assert latencies == [pytest.approx(0.5)]
    # where each false positive falls: the next nod 0.5 s after a found one's end is "again"
    # while it lies in that one's window; a nod inside the shake is a look-alike
    assert false_positive_kinds(events, truth) == [None, "again", "other_gesture", "unlabelled", "unlabelled"]
    overlapping = [(1.0, 2.0, "nod"), (2.5, 3.5, "nod")]
    assert false_positive_kinds([Ev(t_s=2.0, label="nod"), Ev(t_s=2.7, label="nod")], overlapping) == [None, "again"]


def test_a_gesture_with_a_single_take_gets_a_larger_ensemble():
    from hmi.recognition.dataset import GestureDataset, Recording, Stream, Take
    from training.members import ensemble_size
    from training.train import TrainSettings

    rec = Recording("r", np.arange(10) / 50.0, np.zeros((10, 1)), ("gyro_x_dps",))
    one = [Take("nod", rec), Take("shake", rec), Take("shake", rec), Take("rest", rec), Take("rest", rec)]
    two = one + [Take("nod", rec)]
    assert ensemble_size(GestureDataset("d", takes=one), TrainSettings()).members == 4
    assert ensemble_size(GestureDataset("d", takes=two), TrainSettings()).members == 2
    assert ensemble_size(GestureDataset("d", takes=one), TrainSettings(members=1)).members == 1  # as said
    streamed = GestureDataset("d", takes=one, streams=[Stream("s", rec, [(0.0, 0.1, "nod")])])
    assert ensemble_size(streamed, TrainSettings()).members == 2  # the stream shows a second nod
    assert streamed.performances() == {"nod": 2, "shake": 2}  # rest takes are not performances


def test_a_dataset_of_streams_alone_trains_and_is_checked_on_its_labelled_gestures(tmp_path, dataset):
    """``streams/<name>.csv`` with ``.labels.csv`` and nothing else is a dataset (issue 13's layout):
    the model is checked on the streams' own gestures (a raw-count copy: the random-convolution member)."""
    folder = tmp_path / "streams-only" / "streams"
    folder.mkdir(parents=True)
    lines = (dataset / "streams" / "stream00.csv").read_text().splitlines()
    header = ["t_s"] + [f"adc{k}" for k in range(len(lines[0].split(",")) - 1)]  # channels of unknown kind
    (folder / "s.csv").write_text("\n".join([",".join(header)] + lines[1:]) + "\n")
    (folder / "s.labels.csv").write_text((dataset / "streams" / "stream00.labels.csv").read_text())
    out = tmp_path / "s.onnx"
    proc = subprocess.run([sys.executable, "-m", "hmi", "train", "--data", str(folder.parent), "--out", str(out),
                           "--seed", "1"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    n = len((folder / "s.labels.csv").read_text().strip().splitlines()) - 1
    assert f"of its own gestures ({n}: the takes and the streams' labelled ones)" in proc.stdout
    assert "random-convolution member 2 of 2" in proc.stdout
    assert "2 random-convolution members" in out.with_suffix(".md").read_text()
    from hmi.recognition.onnx_model import GestureModel
    from training.export import ROCKET_ENSEMBLE_THRESHOLD

    assert set(GestureModel(str(out)).thresholds.values()) == {ROCKET_ENSEMBLE_THRESHOLD}  # their own scale


def test_few_takes_count_a_streams_performances_and_quote_the_shared_set_like_the_data():
    from hmi.recognition.dataset import GestureDataset, Recording, Stream, Take
    from training.outcome import few_takes_advice

    rec = Recording("r", np.arange(100) / 50.0, np.zeros((100, 1)), ("adc0",))
    stream = Stream("s", rec, [(0.1, 0.5, "wave"), (0.6, 0.9, "tap"), (1.0, 1.3, "tap"), (1.4, 1.8, "tap")])
    (line,) = few_takes_advice(GestureDataset("d", streams=[stream]))
    assert line.startswith("few takes: wave (1).") and "tap" not in line.split(".")[0]
    assert "ActRecTut" in line and "digits" not in line  # continuous data: the streams' figures
    (isolated,) = few_takes_advice(GestureDataset("d", takes=[Take("nod", rec), Take("nod", rec)]))
    assert "few takes: nod (2)" in isolated and "digits" in isolated
    assert few_takes_advice(GestureDataset("d", takes=[Take("nod", rec)] * 3)) == []


def _first_takes(dataset, folder, labels, n: int):
    """A dataset folder of the first ``n`` takes of each of ``labels`` from ``dataset``."""
    import shutil

    for label in labels:
        (folder / label).mkdir(parents=True)
        for name in sorted(p.name for p in (dataset / label).glob("*.csv"))[:n]:
            shutil.copy(dataset / label / name, folder / label / name)
    return folder


def _hmi_train(folder, out, *extra: str):
    """``hmi train`` on ``folder`` with one CNN member, seed 1, and ``extra``."""
    return subprocess.run([sys.executable, "-m", "hmi", "train", "--data", str(folder), "--out", str(out),
                           "--members", "1", "--seed", "1", *extra], capture_output=True, text=True, timeout=600)


def test_two_takes_train_with_what_to_expect_and_a_model_that_cannot_tell_is_not_written(tmp_path, dataset):
    import shutil

    few = _first_takes(dataset, tmp_path / "few", ("nod", "shake", "rest"), 2)
    out = tmp_path / "few.onnx"
    proc = _hmi_train(few, out, "--epochs", "40")
    assert proc.returncode == 0, proc.stderr
    assert "few takes: nod (2), shake (2)" in proc.stdout and "record more takes" in proc.stdout
    assert out.exists() and "of its own gestures (4: the takes" in proc.stdout
    # three gestures whose takes are one and the same movement: no model can tell them apart
    same = tmp_path / "same"
    take = sorted((dataset / "nod").glob("*.csv"))[0]
    for label in ("a", "b", "c"):
        (same / label).mkdir(parents=True)
        for k in range(2):
            shutil.copy(take, same / label / f"t{k}.csv")
    bad = tmp_path / "same.onnx"
    proc = _hmi_train(same, bad, "--epochs", "10")
    assert proc.returncode == 2 and "so it was not written" in proc.stderr
    assert not bad.exists() and not list(tmp_path.glob(".same*"))
    assert len(proc.stderr.strip().splitlines()) == 1


def test_takes_alone_train_saying_how_each_take_fares_left_out(tmp_path, dataset):
    """Isolated takes (no rest, no streams): ``hmi train`` says how many of the gesture takes its
    MiniRocket-style part names right with each left out in turn, which gestures it takes for
    each other, and what to do; the model card says the same."""
    takes = _first_takes(dataset, tmp_path / "takes", ("nod", "shake"), 3)
    out = tmp_path / "takes.onnx"
    proc = _hmi_train(takes, out, "--epochs", "10")
    assert proc.returncode == 0, proc.stderr
    from hmi.recognition.onnx_model import GestureModel

    said = GestureModel(str(out)).contract["training"]["left_out"]
    assert said["takes"] == 6 and 0 <= said["named"] <= 6
    wrong = sum(n for row in said["confused"].values() for n in row.values())
    assert said["named"] == 6 - wrong and set(said["confused"]) <= {"nod", "shake"}
    line = next(x for x in proc.stdout.splitlines() if x.startswith("each gesture take left out in turn"))
    assert f"named {said['named']} of 6 right" in line
    assert ("record those gestures more distinctly" in line) == bool(wrong)
    assert f"named {said['named']} of 6 right" in out.with_suffix(".md").read_text()


def test_what_hmi_train_says_of_look_alike_gestures():
    from training.outcome import look_alikes

    assert look_alikes(None) == []
    (clean,) = look_alikes({"takes": 6, "named": 6, "confused": {}})
    assert "named 6 of 6 right" in clean and "record" not in clean
    (mixed,) = look_alikes({"takes": 9, "named": 6, "confused": {"nod": {"shake": 2}, "tap": {"nod": 1}}})
    assert "nod taken for shake (2), tap taken for nod (1): these look alike" in mixed
    assert mixed.endswith("record those gestures more distinctly (bigger, or another movement), or more takes "
                          "of them, and train again")


def test_hmi_train_says_when_repeats_have_no_motion_to_re_arm_on():
    from hmi.recognition.features import default_spec
    from training.outcome import repeats_without_rates

    accelerometer = default_spec(["acc_x_mps2", "acc_y_mps2", "acc_z_mps2"])
    both = default_spec(["acc_x_mps2", "acc_y_mps2", "acc_z_mps2", "gyro_x_dps", "gyro_y_dps", "gyro_z_dps"])
    (line,) = repeats_without_rates({"repeats": True}, accelerometer)
    assert line.startswith("repeats without a gyroscope") and "record with the gyroscope" in line
    assert repeats_without_rates({"repeats": True}, both) == []  # re-arms on the gyroscope's motion
    assert repeats_without_rates({"repeats": False}, accelerometer) == []  # no re-arming at all


def test_augmented_takes_are_read_along_their_warped_time_as_interpolation_reads_them():
    from training.augment import AugmentSettings, _at, augment

    rng = np.random.default_rng(7)
    values = rng.normal(size=(5, 3, 40)) * 50
    at = np.sort(rng.uniform(0, 39, (5, 3, 64)), axis=-1)
    at[..., 0], at[..., -1] = 0.0, 39.0  # the ends themselves
    expected = np.array([[np.interp(at[i, k], np.arange(40), values[i, k]) for k in range(3)] for i in range(5)])
    assert np.array_equal(_at(values, at), expected)  # to the bit

    only_warp = AugmentSettings(rotation_rad=0.0, amplitude=(1.0, 1.0), noise=0.0, tremor=0.0)
    ramp = np.tile(np.linspace(-1, 1, 64, dtype=np.float32), (20, 2, 1))
    out = augment(ramp, ("a", "b"), np.ones(2, np.float32), np.random.default_rng(0), only_warp, [])
    assert np.array_equal(out[..., [0, -1]], ramp[..., [0, -1]])  # a take starts and ends where it did
    assert (np.diff(out, axis=-1) >= 0).all()  # time warped, never turned back
    assert np.abs(out - ramp).max() > 0.05  # and warped
    again = augment(ramp, ("a", "b"), np.ones(2, np.float32), np.random.default_rng(0), only_warp, [])
    assert np.array_equal(out, again)  # seeded
