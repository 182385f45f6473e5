"""Text HID captures made with other tools (docs/sensors.md): a first line ``# device=KIND``,
optional ``# feature=HEX`` lines (feature-report replies, report id first) and ``# spi=ADDR:HEX``
lines (Switch SPI reads), then one line per input report ``HOST_T_S,HEX`` — the bytes as
hidapi's ``read()`` returns them. Decoded on the device's own clock (the PlayStation
controllers; the Switch controllers' on the host's, their three frames 5 ms apart);
Bluetooth reports that fail their CRC are counted and dropped, never passed on."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hmi.errors import SourceError
from hmi.io import hid_reports
from hmi.io.devices import DEVICE_KINDS
from hmi.io.hid_decoder import HidDecoder

MAGIC = "# device="


@dataclass(frozen=True)
class HidCapture:
    """A decoded capture: per report the device time, the raw counts and the calibrated values."""

    kind: str
    t_s: np.ndarray
    """(n,) the device's clock, unwrapped, seconds from its first report."""
    host_t_s: np.ndarray
    counts: np.ndarray
    """(n, 6) int: accelerometer x, y, z, gyroscope x, y, z as the device sends them."""
    acc_mps2: np.ndarray
    gyro_dps: np.ndarray
    battery_percent: np.ndarray
    """(n,) charge in percent; NaN while on power."""
    calibration: hid_reports.Calibration
    crc_failures: int
    other_reports: int
    blocks: list = field(default_factory=list)
    """The same samples as the decoder hands the pipeline (:class:`SampleBlock` s)."""


def is_capture(path: str) -> bool:
    """Whether ``path`` starts as a text HID capture does."""
    try:
        with open(path, "rb") as f:
            return f.read(len(MAGIC)) == MAGIC.encode()
    except OSError:
        return False


def read_capture(path: str, sensor_id: int = 1) -> HidCapture:
    """A text HID capture, decoded; a malformed one is refused with the line that is wrong."""
    try:
        with open(path, encoding="ascii") as f:
            lines = f.read().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise SourceError(f"cannot read {path} as a text HID capture ({exc})") from None
    if not lines or not lines[0].startswith(MAGIC):
        raise SourceError(f"{path} is not a text HID capture: its first line must be '# device=KIND'")
    kind = lines[0][len(MAGIC):].strip()
    if kind not in DEVICE_KINDS:
        raise SourceError(f"{path}: unknown device {kind!r}: one of {', '.join(DEVICE_KINDS)}")
    decoder = HidDecoder(kind, sensor_id)
    features: dict[int, bytes] = {}
    spi: dict[int, bytes] = {}
    blocks = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            if line.startswith("# feature="):
                data = bytes.fromhex(line[len("# feature="):].strip())
                features[data[0]] = data
                continue
            if line.startswith("# spi="):
                address, data = line[len("# spi="):].strip().split(":", 1)
                spi[int(address, 16)] = bytes.fromhex(data)
                continue
            if line.startswith("#"):
                continue
            t_text, hex_text = line.split(",", 1)
            t, report = float(t_text), bytes.fromhex(hex_text.strip())
        except (ValueError, IndexError):
            raise SourceError(f"{path}:{number}: not 'HOST_T_S,HEX' (or a # feature= / # spi= "
                              f"line): {line[:60]!r}") from None
        try:
            decoder.feed(report, t, strict=True)
        except ValueError as exc:
            raise SourceError(f"{path}:{number}: {exc}") from None
        if number % 8 == 0:  # small blocks, as a live controller gives them
            blocks += decoder.take().blocks
    blocks += decoder.take().blocks
    if not blocks:
        raise SourceError(f"{path} holds no {kind} input report with motion data")
    if decoder.switch:
        cal = hid_reports.switch_calibration(spi)
    else:
        cal = hid_reports.calibration(kind, features.get(hid_reports.CALIBRATION_FEATURE[kind]))
    counts = np.concatenate([b.counts for b in blocks])
    acc, gyro = counts[:, 0:3].astype(float), counts[:, 3:6].astype(float)
    return HidCapture(kind, np.concatenate([b.t_s for b in blocks]),
                      np.concatenate([b.host_t_s for b in blocks]), counts,
                      (acc - cal.acc_bias) * cal.acc_scale, (gyro - cal.gyro_bias) * cal.gyro_scale,
                      np.concatenate([b.battery_percent for b in blocks]), cal,
                      decoder.crc_failures, decoder.counters.frames_unknown, blocks)


def csv_lines(cap: HidCapture, sensor: int = 1):
    """``t_s, sensor``, the raw counts, then the calibrated columns (hmi export)."""
    yield ("t_s,sensor,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z,acc_x_mps2,acc_y_mps2,acc_z_mps2,"
           "gyro_x_dps,gyro_y_dps,gyro_z_dps\n")
    for i in range(len(cap.t_s)):
        yield (f"{cap.t_s[i]:.6f},{sensor}," + ",".join(str(int(v)) for v in cap.counts[i]) + ","
               + ",".join(f"{v:.5f}" for v in cap.acc_mps2[i]) + ","
               + ",".join(f"{v:.4f}" for v in cap.gyro_dps[i]) + "\n")
