"""Calibration files: one versioned JSON file per WISP (docs/calibration.md).

For each sensor type the model is ``physical = M @ (raw - b)``: ``b`` in counts, ``M`` in
units per count, units m/s^2 (accelerometer), deg/s (gyroscope) and unitless, |m| = 1,
positive towards magnetic north (magnetometer). Each section keeps its provenance.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field

import numpy as np

from hmi import __version__
from hmi.calibration.quality import check_quality
from hmi.errors import CalibrationError
from hmi.files import replace_keeping_previous
from hmi.io.counts import SI_COUNTS, CountFormat

FORMAT = "wisp-hmi calibration"
VERSION = 1
FACTORY_MODEL = "factory (device)"
"""The model of a section taken from the device itself (a game controller's factory calibration)."""
SECTIONS = {"accelerometer": "m/s^2", "gyroscope": "deg/s", "magnetometer": "normalised"}


@dataclass(frozen=True)
class SensorCalibration:
    """``physical = matrix @ (raw - bias_counts)`` for one sensor type."""

    bias_counts: np.ndarray
    """(3,) float64 counts."""
    matrix: np.ndarray
    """(3, 3) float64 physical units per count."""
    unit: str
    model: str
    """Which fit made it, e.g. '8-parameter Newton (paper)'."""
    residual_rms: float
    """The fit's own residual, in ``unit`` (lower is better; compared before replacing)."""
    provenance: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        b = np.asarray(self.bias_counts, dtype=float)
        m = np.asarray(self.matrix, dtype=float)
        if b.shape != (3,) or m.shape != (3, 3) or not (np.all(np.isfinite(b))
                                                        and np.all(np.isfinite(m))):
            raise CalibrationError("a calibration needs a finite 3-vector bias and 3x3 matrix")
        object.__setattr__(self, "bias_counts", b)
        object.__setattr__(self, "matrix", m)

    def apply(self, counts: np.ndarray, bias_counts: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) counts -> (n, 3) physical; ``bias_counts`` overrides the stored bias
        (the gyroscope's bias is taken from rest at the start of each run)."""
        b = self.bias_counts if bias_counts is None else bias_counts
        return (np.asarray(counts, dtype=float) - b) @ self.matrix.T

    @property
    def counts_per_unit(self) -> float:
        """The mean sensitivity, counts per physical unit (the WISP gyroscope's 2.73 counts per
        deg/s; a game controller's 16; thresholds given in units use it)."""
        return float(3.0 / np.sum(np.linalg.norm(self.matrix, axis=1)))

    def to_dict(self) -> dict:
        return {"model": self.model, "unit": self.unit,
                "bias_counts": self.bias_counts.tolist(), "matrix": self.matrix.tolist(),
                "residual_rms": None if np.isnan(self.residual_rms) else self.residual_rms,
                "provenance": self.provenance}

    @classmethod
    def from_dict(cls, d: dict, where: str) -> "SensorCalibration":
        try:
            return cls(bias_counts=np.array(d["bias_counts"], dtype=float),
                       matrix=np.array(d["matrix"], dtype=float), unit=str(d["unit"]),
                       model=str(d["model"]),
                       residual_rms=float("nan") if d["residual_rms"] is None else float(d["residual_rms"]),
                       provenance=dict(d.get("provenance", {})))
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f"{where} is malformed ({exc}): calibrate again, or restore "
                                   "the file from a backup") from None


@dataclass
class WispCalibration:
    """Everything known about one WISP's calibration."""

    sensor_id: int | None = None
    sections: dict[str, SensorCalibration] = field(default_factory=dict)
    noise: dict | None = None
    """The sensor's measured noise (:class:`hmi.calibration.noise.NoiseFigures` as a dict)."""
    fusion: dict | None = None
    """The fusion settings that follow from it, with their source (docs/fusion.md); the
    calibration steps write them, ``hmi fuse`` and ``hmi run`` only read them."""
    counts: dict | None = None
    """How wide and whether signed its raw counts are (``{"bits": 16, "signed": true}``); None:
    a WISP's 12-bit unsigned (:class:`hmi.io.counts.CountFormat`)."""
    device: dict | None = None
    """The device it belongs to, ``{"kind": ..., "serial": ...}`` (a game controller, a phone);
    None for a WISP, which the sensor id names. Never applied to another device."""

    @property
    def count_format(self) -> CountFormat:
        """As the file says; a device without counts (a phone): its values at fixed resolution;
        else a WISP's."""
        if self.counts is None and self.device is not None:
            return SI_COUNTS
        return CountFormat.from_dict(self.counts)

    def get(self, section: str) -> SensorCalibration | None:
        return self.sections.get(section)

    def require(self, section: str, path: str, command: str) -> SensorCalibration:
        cal = self.sections.get(section)
        if cal is None:
            raise CalibrationError(f"{path} has no {section} calibration: run `{command}` first")
        return cal

    def to_dict(self) -> dict:
        extra = {k: v for k, v in (("counts", self.counts), ("device", self.device), ("noise", self.noise),
                                   ("fusion", self.fusion)) if v}
        return {"format": FORMAT, "version": VERSION, "sensor_id": self.sensor_id,
                **{name: cal.to_dict() for name, cal in self.sections.items()}, **extra}


def load(path: str) -> WispCalibration:
    """Read a calibration file; a missing, unreadable or foreign file is a
    :class:`CalibrationError` that says what to do."""
    try:
        with open(path) as f:
            data = json.load(f)
    except FileNotFoundError:
        raise CalibrationError(f"no calibration file at {path}: check the path, or create "
                               "one with `hmi calibrate accel`") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CalibrationError(f"{path} is not a readable calibration file ({exc}): restore "
                               "it from a backup or calibrate again") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CalibrationError(f"{path} is not a wisp-hmi calibration file")
    if data.get("version") != VERSION:
        raise CalibrationError(f"{path} is calibration format version {data.get('version')}; "
                               f"this wisp-hmi reads version {VERSION}: upgrade wisp-hmi")
    cal = WispCalibration(sensor_id=data.get("sensor_id"))
    for name in SECTIONS:
        if name in data:
            cal.sections[name] = SensorCalibration.from_dict(data[name], f"{path}: {name}")
    counts = data.get("counts")
    if counts is not None:
        try:
            cal.counts = CountFormat.from_dict(counts).to_dict()
        except (KeyError, TypeError, ValueError):
            raise CalibrationError(f"{path}: the counts section must give bits (8-32) and signed: "
                                   "calibrate again, or restore the file from a backup") from None
    device = data.get("device")
    if device is not None:
        if not (isinstance(device, dict) and isinstance(device.get("kind"), str)
                and isinstance(device.get("serial", ""), str)):
            raise CalibrationError(f"{path}: the device section must name a kind and a serial: "
                                   "calibrate again, or restore the file from a backup")
        cal.device = {"kind": device["kind"], "serial": device.get("serial", "")}
    for name in ("noise", "fusion"):
        value = data.get(name)
        if value is None:
            continue
        numbers = {k: v for k, v in value.items() if k != "source"} if isinstance(value, dict) else None
        if numbers is None or not all(v is None or (isinstance(v, (int, float))
                                                    and not isinstance(v, bool)
                                                    and np.isfinite(v)) for v in numbers.values()):
            raise CalibrationError(f"{path}: the {name} section is not a table of numbers: "
                                   "measure it again (hmi calibrate noise)")
        setattr(cal, name, value)
    return cal


def store_noise(path: str, cal: WispCalibration, noise: dict, fusion: dict) -> None:
    """Store the sensor's measured noise and the fusion settings it gives (other sections
    kept); the previous file is kept as ``PATH.bak``."""
    cal.noise, cal.fusion = noise, fusion
    replace_keeping_previous(path, [json.dumps(cal.to_dict(), indent=2) + "\n"])


def check_device(cal: WispCalibration, path: str, kind: str, serial: str) -> None:
    """A calibration file that names its device is only applied to that device."""
    if cal.device is None:
        raise CalibrationError(f"{path} is a WISP's calibration and this sensor is a {kind}: "
                               "name another file in the profile (or none: the controller's own "
                               "calibration is the start)")
    if cal.device["kind"] != kind or (cal.device["serial"] and serial and cal.device["serial"] != serial):
        raise CalibrationError(f"{path} is the calibration of the {cal.device['kind']} "
                               f"{cal.device['serial'] or ''}".rstrip() + f", not of this {kind} "
                               f"{serial}".rstrip() + ": name this controller's own file in the "
                               "profile, or calibrate it")


def load_or_empty(path: str | None) -> WispCalibration:
    """The calibration at ``path``, or an empty one when there is no file yet."""
    return load(path) if path and os.path.exists(path) else WispCalibration()


def provenance(procedure: str, sources: list[str], **extra) -> dict:
    """The provenance block stored with each fit: date, procedure, input files, version and extra
    details."""
    return {"date": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "procedure": procedure,
            "sources": sources, "hmi_version": __version__, **extra}


def save(path: str, cal: WispCalibration, section: str, new: SensorCalibration, *,
         keep_worse: bool = False, accept_poor_fit: bool = False) -> None:
    """Store ``new`` as ``section`` of ``cal`` and write it to ``path`` (other sections kept),
    atomically; the previous version of the file is kept as ``PATH.bak``.

    A fit past its procedure's quality limit (:mod:`hmi.calibration.quality`, scaled for a
    sensor noisier than a WISP by the noise the file holds) is refused unless
    ``accept_poor_fit``. The section ``cal`` already holds (the file being extended) is kept
    when it has a lower residual, or was made by another method (whose residual does not
    compare), unless ``keep_worse``: a worse fit never replaces a better one by accident. A
    section the device itself gave (its factory calibration) is the start, never a rival."""
    check_quality(section, new.residual_rms, accept_poor_fit=accept_poor_fit, noise=cal.noise)
    existing = cal.get(section)
    if existing is not None and existing.model == FACTORY_MODEL:
        existing = None  # the device's own calibration is where a fit starts, not a rival
    if existing is not None and not keep_worse and existing.model != new.model:
        raise CalibrationError(
            f"the stored {section} fit was made another way ({existing.model}); the two "
            "residuals do not compare: kept the old one; add --keep-worse to replace it")
    if existing is not None and not keep_worse and new.residual_rms > existing.residual_rms:
        raise CalibrationError(
            f"the new {section} fit (residual {new.residual_rms:.4g} {new.unit}) is worse than "
            f"the stored one ({existing.residual_rms:.4g}): kept the old one; add --keep-worse "
            "to store the new one anyway")
    cal.sections[section] = new
    # a calibration file is extended step by step in place: the version it had is kept
    replace_keeping_previous(path, [json.dumps(cal.to_dict(), indent=2) + "\n"])
