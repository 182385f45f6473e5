"""What the decoder hands downstream: per-sensor blocks of raw samples, gaps, link events."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hmi.io.protocol import CHANNELS, N_CHANNELS, SAMPLE_RATE_HZ


@dataclass(frozen=True)
class SampleBlock:
    """Consecutive-in-time raw samples of one sensor (there may be gaps between rows)."""

    sensor_id: int
    sample_index: np.ndarray
    """(n,) int64 sample number on the network's common 40 Hz clock, strictly increasing."""
    t_s: np.ndarray
    """(n,) float64 sensor-clock time in seconds, ``sample_index / 40`` from the session origin."""
    host_t_s: np.ndarray
    """(n,) float64 host monotonic time in seconds when the sample's bytes were read."""
    counts: np.ndarray
    """(n, 9) uint16 raw 12-bit counts, columns in ``channels`` order."""
    battery_v: np.ndarray
    """(n,) float32 battery voltage reported in the sample's packet, volts."""
    flags: np.ndarray
    """(n,) uint8 status flags of the sample's packet (protocol.FLAG_*)."""
    channels: tuple[str, ...] = field(default=CHANNELS)

    def __post_init__(self) -> None:
        n = len(self.sample_index)
        for name in ("t_s", "host_t_s", "battery_v", "flags"):
            if getattr(self, name).shape != (n,):
                raise ValueError(f"SampleBlock.{name} must have shape ({n},)")
        if self.counts.shape != (n, N_CHANNELS):
            raise ValueError(f"SampleBlock.counts must have shape ({n}, {N_CHANNELS})")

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
    def mag_counts(self) -> np.ndarray:
        """(n, 3) magnetometer counts."""
        return self.counts[:, 6:9]


@dataclass(frozen=True)
class Gap:
    """Packets of one sensor that never arrived intact, found from a sequence jump."""

    sensor_id: int
    first_sample_index: int
    """First missing sample on the common 40 Hz clock."""
    n_samples: int
    """Missing samples (two per missing packet)."""
    n_corrupt_packets: int
    """Of the missing packets, how many arrived with a damaged body (frame check failed)."""
    host_t_s: float
    """Host time at which the gap was noticed."""

    @property
    def t_s(self) -> float:
        return self.first_sample_index / SAMPLE_RATE_HZ

    @property
    def duration_s(self) -> float:
        return self.n_samples / SAMPLE_RATE_HZ


@dataclass(frozen=True)
class LinkEvent:
    """The connection to the base station opened, closed or failed."""

    kind: str
    """'connected' or 'disconnected'."""
    host_t_s: float
    detail: str = ""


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

    def __bool__(self) -> bool:
        return bool(self.blocks or self.gaps or self.links)

    @property
    def n_samples(self) -> int:
        return sum(len(b) for b in self.blocks)
