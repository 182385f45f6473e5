"""Text HID captures of PlayStation controllers: reports built here from the documented layout
(hid-playstation.c's offsets, written out in this test), decoded by hmi export."""

from __future__ import annotations

import csv
import struct
import zlib

import numpy as np
import pytest

from hmi.cli import main
from hmi.io.hid_capture import read_capture
from hmi.io.hid_reports import calibration

G = 9.80665


def ds4_usb(stamp, gyro, acc, battery=7):
    r = bytearray(64)
    r[0] = 0x01
    struct.pack_into("<H", r, 10, stamp)  # 1 id + 4 sticks + 3 buttons + 2 triggers
    struct.pack_into("<3h3h", r, 13, *gyro, *acc)  # after 1 byte of temperature
    r[30] = 0x10 | battery  # status: cable, level
    return bytes(r)


def with_crc(r: bytearray) -> bytes:
    struct.pack_into("<I", r, len(r) - 4, zlib.crc32(bytes(r[:-4]), zlib.crc32(b"\xa1")))
    return bytes(r)


def ds4_bt(stamp, gyro, acc, battery=5):
    r = bytearray(78)
    r[0] = 0x11  # then two bytes before the common part
    struct.pack_into("<H", r, 12, stamp)
    struct.pack_into("<3h3h", r, 15, *gyro, *acc)
    r[32] = battery
    return with_crc(r)


def dualsense_bt(stamp, gyro, acc):
    r = bytearray(78)
    r[0], r[1] = 0x31, 0x10
    struct.pack_into("<3h3h", r, 17, *gyro, *acc)  # 2 + 6 axes + seq + 4 buttons + 4 reserved
    struct.pack_into("<I", r, 29, stamp)
    return with_crc(r)


def ds4_usb_calibration():
    # 0x02: 3 biases; pitch+, pitch-, yaw+, yaw-, roll+, roll-; speed+, speed-; acc x+ x- ...
    return struct.pack("<B17h", 0x02, 10, -5, 3, 8800, -8700, 8900, -8800, 8850, -8750, 540, 540,
                       8200, -8180, 8190, -8210, 8300, -8100) + bytes(2)


def write(path, kind, reports, feature=None, t0=100.0, dt=0.004):
    lines = [f"# device={kind}"] + ([f"# feature={feature.hex()}"] if feature else [])
    lines += [f"{t0 + i * dt:.6f},{r.hex()}" for i, r in enumerate(reports)]
    path.write_text("\n".join(lines) + "\n")


def test_factory_calibration_and_its_fallbacks():
    cal = calibration("dualshock4-usb", ds4_usb_calibration())
    np.testing.assert_allclose(cal.gyro_bias, [10, -5, 3])
    np.testing.assert_allclose(cal.gyro_scale, [1080 / 17500, 1080 / 17700, 1080 / 17600])
    np.testing.assert_allclose(cal.acc_bias, [10, -10, 100])
    np.testing.assert_allclose(cal.acc_scale, 2 * G / np.array([16380, 16400, 16400]))
    bt = bytearray(ds4_usb_calibration())
    bt[0] = 0x05  # over Bluetooth the plus values come first, then the minus ones
    assert not np.allclose(calibration("dualshock4-bt", bytes(bt)).gyro_scale, cal.gyro_scale)
    zeros = calibration("dualshock4-usb", bytes([0x02]) + bytes(36))  # a clone's empty reply
    assert "nominal" in zeros.source and zeros.gyro_scale[0] == pytest.approx(2048 / 32767)
    assert "nominal" in calibration("dualsense-usb", None).source


def test_ds4_usb_capture_exports_on_the_device_clock_across_wraps(tmp_path, capsys):
    # 250 Hz: 750 steps of 16/3 us; the 16-bit counter wraps every 87 reports
    reports = [ds4_usb((k * 750) % 65536, (10 + k, -5, 3), (10, 8182, 100)) for k in range(200)]
    # a 1-s gap (the link dropped): the host clock says how many wraps it missed
    reports += [ds4_usb(((200 + 250) * 750 + k * 750) % 65536, (10, -5, 3), (10, 8182, 100))
                for k in range(10)]
    path = tmp_path / "ds4.txt"
    lines = ["# device=dualshock4-usb", f"# feature={ds4_usb_calibration().hex()}"]
    lines += [f"{100 + k * 0.004:.6f},{r.hex()}" for k, r in enumerate(reports[:200])]
    lines += [f"{100 + (450 + k) * 0.004:.6f},{r.hex()}" for k, r in enumerate(reports[200:])]
    path.write_text("\n".join(lines) + "\n")
    cap = read_capture(str(path))
    np.testing.assert_allclose(np.diff(cap.t_s[:200]), 0.004, atol=1e-9)
    assert cap.t_s[200] == pytest.approx(450 * 0.004, abs=1e-6)
    assert cap.gyro_dps[0, 0] == pytest.approx(0.0) and cap.gyro_dps[5, 0] == pytest.approx(5 * 1080 / 17500)
    assert cap.acc_mps2[0, 1] == pytest.approx(G * 2 * 8192 / 16400)
    assert np.isnan(cap.battery_percent).all()  # on the cable: no low-battery warning
    out = tmp_path / "ds4.csv"
    assert main(["export", str(path), "--csv", str(out)]) == 0
    text = capsys.readouterr().out
    assert "dualshock4-usb: 210 reports" in text and "factory gyroscope" in text
    rows = list(csv.DictReader(out.open()))
    assert list(rows[0])[:8] == ["t_s", "sensor", "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z"]
    assert rows[1]["gyro_x"] == "11" and float(rows[1]["t_s"]) == pytest.approx(0.004)


def test_bluetooth_reports_failing_the_crc_are_counted_and_dropped(tmp_path, capsys):
    good = [ds4_bt(k * 750, (0, 0, 0), (0, 8192, 0)) for k in range(20)]
    bad = bytearray(good[7])
    bad[20] ^= 0xFF  # a flipped byte in the accelerometer
    reduced = bytes([0x01]) + bytes(9)  # before the switch to full reports
    path = tmp_path / "bt.txt"
    write(path, "dualshock4-bt", good[:7] + [bytes(bad)] + good[8:] + [reduced])
    cap = read_capture(str(path))
    assert cap.crc_failures == 1 and cap.other_reports == 1 and len(cap.t_s) == 19
    assert (cap.counts[:, 1] == 8192).all()  # the damaged one never came through
    assert main(["export", str(path), "--csv", str(tmp_path / "bt.csv")]) == 0
    text = capsys.readouterr().out
    assert "1 Bluetooth reports failed their CRC" in text and "nominal scale" in text


def test_dualsense_bluetooth_32_bit_clock(tmp_path):
    path = tmp_path / "ds.txt"
    write(path, "dualsense-bt", [dualsense_bt(1_000_000 + k * 12_000, (k, 0, 0), (0, 0, 8192))
                                 for k in range(50)])
    cap = read_capture(str(path))
    np.testing.assert_allclose(np.diff(cap.t_s), 0.004, atol=1e-9)  # 12000 x 1/3 us
    assert cap.counts[3, 3] == 3


@pytest.mark.parametrize("text, message", [
    ("# device=joycon-r\n1.0,30\n", "49 bytes or more"),
    ("# device=joycon-r\n# spi=60xx:00\n", "not 'HOST_T_S,HEX'"),
    ("# device=toaster\n", "unknown device"),
    ("# device=dualshock4-usb\n1.0,zz\n", "not 'HOST_T_S,HEX'"),
    ("# device=dualshock4-usb\n1.0,0102\n", "is 64 bytes"),
    ("# device=dualshock4-usb\n", "holds no dualshock4-usb input report"),
])
def test_bad_captures_are_refused_in_one_line(tmp_path, capsys, text, message):
    path = tmp_path / "c.txt"
    path.write_text(text)
    assert main(["export", str(path), "--csv", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize("kind", ["dualshock4-usb", "dualshock4-bt", "dualsense-usb", "dualsense-bt",
                                  "joycon-r", "procontroller-bt"])
def test_a_simulated_controller_decodes_to_its_truth(tmp_path, capsys, kind):
    cap_path, out = tmp_path / "c.txt", tmp_path / "c.csv"
    assert main(["simulate", "--device", kind, "--seconds", "8", "--seed", "3", "--corrupt", "0.03",
                 "--out", str(cap_path)]) == 0
    assert "(simulated)" in capsys.readouterr().out
    assert main(["export", str(cap_path), "--csv", str(out)]) == 0
    text = capsys.readouterr().out
    switch = kind in ("joycon-r", "procontroller-bt")
    rate = 200 if switch else 250
    assert f"({rate} Hz)" in text
    assert ("factory calibration (SPI 0x6020)" if switch else "factory gyroscope and factory") in text
    assert ("failed their CRC" in text) == (kind.endswith("-bt") and not switch)
    got = np.genfromtxt(out, delimiter=",", names=True)
    truth = np.genfromtxt(str(cap_path) + ".truth.csv", delimiter=",", names=True)
    rows = np.rint(got["t_s"] * rate).astype(int)  # each report's time puts it in place
    for axis in "xyz":
        gyro_error = got[f"gyro_{axis}_dps"] - truth[f"gyro_{axis}_dps"][rows]
        acc_error = got[f"acc_{axis}_mps2"] - truth[f"acc_{axis}_mps2"][rows]
        assert np.sqrt(np.mean(gyro_error**2)) < 0.15  # noise 1.5 counts of 0.06 deg/s + rounding
        # the simulated noise: 6 counts of 0.0012 m/s^2 (PlayStation), 8 of 0.0024 (Switch)
        assert np.sqrt(np.mean(acc_error**2)) < (0.03 if switch else 0.012)
    assert main(["simulate", "--device", kind, "--seconds", "1"]) == 2
    assert "give --out" in capsys.readouterr().err


def switch_report(timer, frames, battery_nibble=0x8):
    r = bytearray(49)
    r[0], r[1], r[2] = 0x30, timer & 0xFF, battery_nibble << 4
    for at, (acc, gyro) in zip((13, 25, 37), frames):  # accelerometer x, y, z, then gyroscope
        struct.pack_into("<3h3h", r, at, *acc, *gyro)
    return bytes(r)


def test_switch_reports_give_three_frames_with_the_spi_calibration(tmp_path):
    factory = struct.pack("<12h", 50, -30, 20, 16384, 16384, 16384, 10, -8, 5, 13371, 13371, 13371)
    frames = [((100 * k, 0, 4096), (10 + k, -8, 5)) for k in range(3)]
    path = tmp_path / "jc.txt"
    lines = ["# device=joycon-r", f"# spi=6020:{factory.hex()}"]
    lines += [f"{5.0 + i * 0.015:.6f},{switch_report(i * 3, frames).hex()}" for i in range(20)]
    lines.append(f"5.4,{bytes([0x3F]).hex()}")  # a simple report before the IMU is on
    path.write_text("\n".join(lines) + "\n")
    cap = read_capture(str(path))
    assert len(cap.t_s) == 60 and cap.other_reports == 1
    np.testing.assert_allclose(np.diff(cap.t_s), 0.005, atol=1e-6)  # 5 ms apart, 15 ms a report
    assert cap.acc_mps2[0, 2] == pytest.approx(4096 * 4 / (16384 - 20) * G)
    assert cap.acc_mps2[1, 0] == pytest.approx(100 * 4 / (16384 - 50) * G)
    assert cap.gyro_dps[0, 0] == pytest.approx(0.0) and cap.gyro_dps[2, 0] == pytest.approx(2 * 936 / (13371 - 10))
    assert "factory calibration" in cap.calibration.source and (cap.battery_percent == 100).all()
    user = b"\xb2\xa1" + struct.pack("<12h", 0, 0, 0, 16384, 16384, 16384, 0, 0, 0, 13371, 13371, 13371)
    path.write_text("\n".join(lines[:2] + [f"# spi=8026:{user.hex()}"] + lines[2:]) + "\n")
    cap = read_capture(str(path))
    assert "user calibration" in cap.calibration.source  # the user's replaces the factory's
    assert cap.gyro_dps[0, 0] == pytest.approx(10 * 936 / 13371)
    path.write_text("\n".join(lines[:1] + lines[2:]) + "\n")
    assert "nominal" in read_capture(str(path)).calibration.source


def test_fuse_reads_a_controller_capture(tmp_path, capsys):
    from scipy.spatial.transform import Rotation

    cap_path, out = tmp_path / "ds.txt", tmp_path / "fused.csv"
    assert main(["simulate", "--device", "dualsense-usb", "--seconds", "20", "--out", str(cap_path)]) == 0
    assert main(["fuse", str(cap_path), "--out", str(out), "--live"]) == 0
    assert "no magnetometer columns" in capsys.readouterr().out
    fused = np.genfromtxt(out, delimiter=",", names=True)
    truth = np.genfromtxt(str(cap_path) + ".truth.csv", delimiter=",", names=True)
    assert len(fused) == len(truth)  # one row per report
    q = Rotation.from_quat(np.column_stack([fused["q_x"], fused["q_y"], fused["q_z"], fused["q_w"]]))
    acc = np.column_stack([truth[f"acc_{c}_mps2"] for c in "xyz"])
    up = q.apply(acc)  # the specific force in the earth frame: gravity's reaction, up
    assert np.median(up[:, 2]) == pytest.approx(9.81, abs=0.1)
    assert np.median(np.linalg.norm(up[:, :2], axis=1)) < 0.3  # the inclination is right
    assert main(["fuse", str(cap_path), "--out", str(tmp_path / "x.csv"), "--sensor", "2"]) == 2
    assert "controller capture" in capsys.readouterr().err
