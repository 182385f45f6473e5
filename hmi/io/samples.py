"""What the decoder hands downstream: per-sensor blocks of raw samples, gaps, link events."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hmi.io.protocol import CHANNELS, SAMPLE_RATE_HZ

SIX_AXES = CHANNELS[:6]
"""Accelerometer and gyroscope only (a game controller, a phone without magnetometer)."""
MIN_RATE_HZ, MAX_RATE_HZ = 25.0, 1000.0
"""The sample rates the stages are made for."""


@dataclass(frozen=True)
class SampleBlock:
    """Consecutive-in-time raw samples of one sensor (there may be gaps between rows).

    Any inertial sensor: 9 axes (``CHANNELS``) or 6 (``SIX_AXES``), integer counts of any
    width and sign (the WISP's are unsigned 12-bit), at its own rate on its own clock."""

    sensor_id: int
    sample_index: np.ndarray
    """(n,) int64 sample number on the sensor's clock (the WISP network's common 40 Hz clock),
    strictly increasing."""
    t_s: np.ndarray
    """(n,) float64 sensor-clock time in seconds from the session origin."""
    host_t_s: np.ndarray
    """(n,) float64 host monotonic time in seconds when the sample's bytes were read."""
    counts: np.ndarray
    """(n, len(channels)) integer raw counts, columns in ``channels`` order."""
    battery_v: np.ndarray
    """(n,) float32 battery voltage reported in the sample's packet, volts."""
    flags: np.ndarray
    """(n,) uint8 status flags of the sample's packet (protocol.FLAG_*)."""
    channels: tuple[str, ...] = field(default=CHANNELS)
    """``CHANNELS`` (9 axes) or ``SIX_AXES``."""
    rate_hz: float = SAMPLE_RATE_HZ
    """The sensor's nominal sample rate on its clock, Hz (``t_s`` has the actual times)."""
    clock: str = "wisp-network"
    """Whose clock ``sample_index`` and ``t_s`` count on: the WISP network's, or a device kind's
    own (``dualsense-usb``, ...)."""
    battery_percent: np.ndarray | None = None
    """(n,) float32 charge in percent for a device that reports a level, not volts (a game
    controller, a phone); NaN while it is on power. None for a WISP (``battery_v``)."""

    def __post_init__(self) -> None:
        n = len(self.sample_index)
        for name in ("t_s", "host_t_s", "battery_v", "flags", "battery_percent"):
            if getattr(self, name) is not None and getattr(self, name).shape != (n,):
                raise ValueError(f"SampleBlock.{name} must have shape ({n},)")
        if self.channels not in (CHANNELS, SIX_AXES):
            raise ValueError(f"SampleBlock.channels must be {CHANNELS} or {SIX_AXES}")
        if self.counts.shape != (n, len(self.channels)):
            raise ValueError(f"SampleBlock.counts must have shape ({n}, {len(self.channels)})")
        if self.counts.dtype.kind not in "iu":
            raise ValueError("SampleBlock.counts must be integer counts")
        if not MIN_RATE_HZ <= self.rate_hz <= MAX_RATE_HZ:
            raise ValueError(f"SampleBlock.rate_hz must be {MIN_RATE_HZ:g}-{MAX_RATE_HZ:g} Hz")

    @property
    def has_magnetometer(self) -> bool:
        return len(self.channels) == 9

    def __len__(self) -> int:
        return len(self.sample_index)

    @property
    def acc_counts(self) -> np.ndarray:
        """(n, 3) accelerometer counts."""
        return self.counts[:, 0:3]

    @property
    def gyro_counts(self) -> np.ndarray:
        """(n, 3) gyroscope counts."""
        return self.counts[:, 3:6]

    @property
    def mag_counts(self) -> np.ndarray | None:
        """(n, 3) magnetometer counts (None for a 6-axis sensor)."""
        return self.counts[:, 6:9] if self.has_magnetometer else None


@dataclass(frozen=True)
class Gap:
    """Packets of one sensor that never arrived intact, found from a sequence jump."""

    sensor_id: int
    first_sample_index: int
    """First missing sample on the sensor's clock (``SampleBlock.sample_index``)."""
    n_samples: int
    """Missing samples (two per missing WISP packet)."""
    n_corrupt_packets: int
    """Of the missing packets, how many arrived with a damaged body (frame check failed)."""
    host_t_s: float
    """Host time at which the gap was noticed."""
    t_s: float = field(kw_only=True)
    """Sensor-clock time of the first missing sample, seconds from the session origin (as
    ``SampleBlock.t_s``)."""
    duration_s: float = field(kw_only=True)
    """How much of the stream is missing, seconds."""


@dataclass(frozen=True)
class LinkEvent:
    """The connection to the base station opened, closed or failed."""

    kind: str
    """'connected' or 'disconnected'."""
    host_t_s: float
    detail: str = ""


@dataclass(frozen=True)
class RawReport:
    """One input report exactly as a device sent it (a game controller's HID report), kept so
    that a log replays through the same decoder."""

    sensor_id: int
    host_t_s: float
    data: bytes


@dataclass
class SensorCounters:
    """Per-sensor packet accounting: ok + lost + corrupt = packets sent between the first
    and the last packet seen."""

    packets_ok: int = 0
    packets_lost: int = 0
    packets_corrupt: int = 0
    packets_duplicate: int = 0
    channel: int = -1
    slot: int = -1
    battery_v: float = float("nan")
    battery_percent: float = float("nan")
    last_host_t_s: float = float("nan")


@dataclass
class StreamCounters:
    """Whole-stream accounting of the decoder."""

    bytes_in: int = 0
    bytes_discarded: int = 0
    frames_corrupt: int = 0
    frames_unknown: int = 0
    sensors: dict[int, SensorCounters] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {
            "bytes_in": self.bytes_in,
            "bytes_discarded": self.bytes_discarded,
            "frames_corrupt": self.frames_corrupt,
            "frames_unknown": self.frames_unknown,
            "sensors": {str(k): vars(v).copy() for k, v in sorted(self.sensors.items())},
        }


@dataclass(frozen=True)
class StreamBatch:
    """Everything one decoding step produced, in arrival order per sensor."""

    blocks: tuple[SampleBlock, ...] = ()
    gaps: tuple[Gap, ...] = ()
    links: tuple[LinkEvent, ...] = ()
    reports: tuple[RawReport, ...] = ()
    """The raw reports the blocks were decoded from, where the source has them (HID)."""

    def __bool__(self) -> bool:
        return bool(self.blocks or self.gaps or self.links or self.reports)

    @property
    def n_samples(self) -> int:
        return sum(len(b) for b in self.blocks)
