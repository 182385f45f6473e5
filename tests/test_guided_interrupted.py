"""Guided sessions interrupted by Ctrl-C (a real SIGINT, raised when the simulated session
reaches a given time) keep exactly the complete parts they report, and exit 130."""

import json
import signal

import pytest

from hmi.cli import main
from hmi.simulator import guided_users


@pytest.fixture(autouse=True)
def ctrl_c_raises():
    """Python's own Ctrl-C handler, whatever the suite was started under: a shell's background job
    starts with SIGINT ignored, and then the raised signal would do nothing."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def interrupt_at(factory, seconds: float):
    """``factory`` with its source's poll sending this process SIGINT once the samples reach
    ``seconds`` of the session."""

    def make(**kwargs):
        made = factory(**kwargs)
        source = made[0] if isinstance(made, tuple) else made
        poll, first = source.poll, []

        def interrupted_poll(timeout):
            batch = poll(timeout)
            for block in batch.blocks:
                if not first:
                    first.append(block.t_s[0])
                if block.t_s[-1] - first[0] >= seconds:
                    signal.raise_signal(signal.SIGINT)  # Python turns it into KeyboardInterrupt
            return batch

        source.poll = interrupted_poll
        return made

    return make


def test_an_interrupted_gesture_session_keeps_its_complete_takes(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(guided_users, "simulated_recording_source",
                        interrupt_at(guided_users.simulated_recording_source, 16.0))
    data = tmp_path / "data"
    code = main(["record-gestures", "--simulate", "--fast", "--auto", "--sensor", "1", "--data",
                 str(data), "--gestures", "nod,shake", "--takes", "2"])
    out, err = capsys.readouterr()
    assert code == 130
    assert "interrupted after" in err and "not recorded:" in err and "rest, activity" in err
    assert len(err.strip().splitlines()) == 1
    reported = sorted(line.strip() for line in out.splitlines() if line.endswith(".csv"))
    on_disk = sorted(str(p.relative_to(data)) for p in data.rglob("*.csv"))
    assert reported == on_disk and 0 < len(on_disk) < 4 and not (data / "rest").exists()
    for path in data.rglob("*.csv"):  # every kept take is whole: the take and its margins
        t = [float(line.split(",")[0]) for line in path.read_text().splitlines()[1:]]
        assert t[-1] - t[0] > 3.5
    assert not list(data.rglob(".tmp-*"))


@pytest.mark.parametrize("stop_s, kept, missing", [
    (30.0, ["deviation"], ["flexion", "rotation"]),
    (6.0, [], None),
])
def test_an_interrupted_rom_session_keeps_the_complete_ranges(tmp_path, monkeypatch, capsys,
                                                              stop_s, kept, missing):
    monkeypatch.setenv("WISP_HMI_HOME", str(tmp_path))
    monkeypatch.setattr(guided_users, "simulated_rom_source",
                        interrupt_at(guided_users.simulated_rom_source, stop_s))
    code = main(["rom", "--simulate", "--fast", "--sensor", "3", "--site", "wrist"])
    out, err = capsys.readouterr()
    assert code == 130 and len(err.strip().splitlines()) == 1
    rom = tmp_path / "users" / "default" / "rom"
    stored = list(rom.glob("*.json")) if rom.exists() else []
    if not kept:
        assert "nothing kept" in err and stored == []
        return
    assert len(stored) == 1 and stored[0].name.endswith("-partial.json")
    assert f"saved {stored[0]}" in out
    session = json.loads(stored[0].read_text())
    assert session["complete"] is False and [a["name"] for a in session["axes"]] == kept
    assert all(m in err for m in missing)
    # the pointer's gains never come from a partial session
    from hmi.app.live_session import latest_rom

    assert latest_rom("default", "wrist") == (None, None)
