"""Property-based fuzzing (hypothesis, derandomised: the same examples every run) of every file
kind a user hands to wisp-hmi: CSV recordings, profiles, calibration files, recording logs and
model files. Each reader either gives back something usable - finite numbers, increasing
time, a valid profile - or raises the project's own error with a one-line message; nothing
else escapes."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hmi.errors import HmiError

ROOT = Path(__file__).parent.parent
FUZZ = settings(max_examples=80, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
WORK = Path(tempfile.mkdtemp(prefix="hmi-fuzz-"))


def written(name: str, data: bytes | str) -> str:
    path = WORK / name
    path.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8", "surrogatepass"))
    return str(path)


def one_line(exc: HmiError) -> None:
    text = str(exc)
    assert text and "\n" not in text and "Traceback" not in text


# --- CSV recordings -------------------------------------------------------------------------

COLUMNS = ["t_s", "sensor", "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "mag_x",
           "mag_y", "mag_z", "note", ""]
CELLS = st.one_of(st.integers(-10, 5000).map(str), st.floats(allow_nan=True).map(repr),
                  st.sampled_from(["", "nan", "inf", "-", "1e309", "x", " 12 ", '"3"', "1,2"]),
                  st.text(max_size=4))


@st.composite
def csv_text(draw):
    header = draw(st.lists(st.sampled_from(COLUMNS), min_size=0, max_size=8))
    if draw(st.booleans()):
        header = ["t_s", *header]
    rows = draw(st.lists(st.lists(CELLS, min_size=0, max_size=len(header) + 1), max_size=12))
    if draw(st.booleans()):  # mostly well-formed time, to get past the first check
        rows = [[f"{0.025 * i:.3f}", *r[1:]] for i, r in enumerate(rows)]
    return "\n".join(",".join(r) for r in [header, *rows]) + draw(st.sampled_from(["", "\n", "\r\n"]))


@FUZZ
@given(csv_text(), st.sampled_from([None, 1, 2]))
def test_csv_recordings_read_or_refuse_in_one_line(text, sensor):
    from hmi.calibration.recording_csv import read_recording
    from hmi.fusion.fuse_job import load_calibrated
    from hmi.recognition.dataset import read_csv_recording

    path = written("rec.csv", text)
    for read in (lambda: read_recording(path, sensor), lambda: read_csv_recording(path, sensor),
                 lambda: load_calibrated(path, None, sensor)):
        try:
            got = read()
        except HmiError as exc:
            one_line(exc)
            continue
        t_s = got[0] if isinstance(got, tuple) else got.t_s
        assert np.all(np.isfinite(t_s)) and np.all(np.diff(t_s) > 0)


# --- profiles ---------------------------------------------------------------------------------

PROFILE_TEXT = (ROOT / "profiles" / "head-mouse.toml").read_text()
TOML_VALUES = st.one_of(st.integers(-10**6, 10**6).map(str), st.floats().map(repr),
                        st.sampled_from(['""', '"nod"', '"../x"', '"/etc/passwd"', "true", "[]",
                                         '["enter"]', "{}", "nan", "inf", '"ctrl+alt+q"', "1979-05-27"]),
                        st.text(max_size=6).map(json.dumps))


@st.composite
def mutated_profile(draw):
    lines = PROFILE_TEXT.splitlines()
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        if "=" in lines[i] and not lines[i].lstrip().startswith("#"):
            key = lines[i].split("=", 1)[0]
            lines[i] = f"{key}= {draw(TOML_VALUES)}"
        elif draw(st.booleans()):
            del lines[i]
        else:
            lines.insert(i, draw(st.sampled_from(["[pointer]", "[[bindings]]", "x = 1", "[", "schema = 1"])))
    return "\n".join(lines) + "\n"


@FUZZ
@given(st.one_of(mutated_profile(), st.text(max_size=200)))
def test_profiles_validate_or_refuse_in_one_line(text):
    from hmi.app.profile_check import check_profile
    from hmi.profiles.schema import load

    path = written("profile.toml", text)
    try:
        profile = load(path)
        check_profile(profile, user="fuzz")
    except HmiError as exc:
        one_line(exc)


# --- calibration files ---------------------------------------------------------------------

def _calibration() -> dict:
    from hmi.simulator.calibrated_wisp import calibrate_simulated_wisp

    return calibrate_simulated_wisp(3, 1).to_dict()


CALIBRATION = _calibration()
JSON_VALUES = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=5),
                        st.lists(st.floats(), max_size=4), st.just([[1, 0, 0], [0, 1, 0]]),
                        st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


@st.composite
def mutated_calibration(draw):
    data = json.loads(json.dumps(CALIBRATION))
    for _ in range(draw(st.integers(1, 3))):
        section = draw(st.sampled_from([None, "accelerometer", "gyroscope", "magnetometer"]))
        node = data if section is None or section not in data else data[section]
        if not isinstance(node, dict) or not node:
            continue
        key = draw(st.sampled_from(sorted(node)))
        if draw(st.integers(0, 4)) == 0:
            del node[key]
        else:
            node[key] = draw(JSON_VALUES)
    return json.dumps(data, allow_nan=True)


@FUZZ
@given(st.one_of(mutated_calibration(), st.binary(max_size=64).map(lambda b: b.decode("latin-1"))))
def test_calibration_files_load_or_refuse_in_one_line(text):
    from hmi.calibration import calibration_file as cf

    path = written("cal.json", text)
    try:
        cal = cf.load(path)
    except HmiError as exc:
        one_line(exc)
        return
    counts = np.full((4, 3), 2048.0)
    for section in cal.sections.values():  # what loads applies to finite numbers
        assert np.all(np.isfinite(section.apply(counts)))


# --- recording logs ---------------------------------------------------------------------------

def _log_bytes() -> bytes:
    from hmi.io.decoder import StreamDecoder
    from hmi.io.recording import LogWriter
    from hmi.simulator.system import SimulationSettings, WispSystem

    system, decoder = WispSystem(SimulationSettings(n_wisps=2, seed=5)), StreamDecoder()
    path = WORK / "good.wlog"
    writer = LogWriter(str(path), source="fuzz")
    for i in range(6):
        writer.write(decoder.feed(system.step(4).data, 0.1 * i), 0.1 * i, decoder.counters)
    writer.close(decoder.counters, 1.0)
    return path.read_bytes()


LOG = _log_bytes()


@st.composite
def mutated_log(draw):
    data = bytearray(LOG)
    for _ in range(draw(st.integers(1, 8))):
        i = draw(st.integers(0, len(data) - 1))
        data[i] = draw(st.integers(0, 255))
    cut = draw(st.integers(0, len(data)))
    return bytes(data[:cut]) if draw(st.booleans()) else bytes(data)


@FUZZ
@given(mutated_log())
def test_logs_read_back_their_whole_records_or_refuse(data):
    from hmi.io.recording import read_log

    path = written("fuzz.wlog", data)
    try:
        log = read_log(path)
    except HmiError as exc:
        one_line(exc)
        return
    for block in log.blocks:
        assert block.counts.shape[1] == 9 and len(block.t_s) == len(block)
        assert np.all(np.isfinite(block.t_s))


# --- model files ------------------------------------------------------------------------------

MODEL = (ROOT / "models" / "default.onnx").read_bytes()


@st.composite
def mutated_model(draw):
    data = bytearray(MODEL)
    kind = draw(st.sampled_from(["cut", "flip", "contract"]))
    if kind == "cut":
        return bytes(data[:draw(st.integers(0, len(data) - 1))])
    if kind == "flip":
        for _ in range(draw(st.integers(1, 16))):
            i = draw(st.integers(0, len(data) - 1))
            data[i] ^= 1 << draw(st.integers(0, 7))
        return bytes(data)
    # the contract in the metadata, made wrong: a model that loads must still be one
    import onnx

    proto = onnx.load_from_string(MODEL)
    entry = next(p for p in proto.metadata_props if p.key == "wisp_hmi")
    contract = json.loads(entry.value)
    key = draw(st.sampled_from(sorted(contract)))
    contract[key] = draw(JSON_VALUES)
    entry.value = json.dumps(contract)
    return proto.SerializeToString()


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(mutated_model())
def test_model_files_load_or_refuse_in_one_line(data):
    from hmi.recognition.onnx_model import GestureModel

    path = written("model.onnx", data)
    try:
        model = GestureModel(path)
    except HmiError as exc:
        one_line(exc)
        return
    assert model.labels and "rest" in model.labels


def teardown_module():
    shutil.rmtree(WORK, ignore_errors=True)
