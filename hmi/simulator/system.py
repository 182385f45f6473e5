"""The whole simulated system: WISPs on a TDMA radio schedule, and the base station's bytes.

Timing model (docs/simulator.md): the base station's beacon starts a 50 ms frame; every
WISP samples at the beacon and 25 ms later, then sends both sample sets in its own 10 ms
slot of the next frame on its channel (3 channels, 5 slots). The frame number in each
packet is the network's common clock, so samples of all WISPs line up. The base station
forwards each packet on USB as it arrives, in slot order (channels of one slot together).
Its crystal runs ``clock_drift_ppm`` off the host's clock.

Faults: each radio packet is lost with probability ``packet_loss`` (the nRF905 drops any
packet whose air CRC fails), and each USB byte is replaced by a different value with
probability ``byte_error_rate``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hmi.errors import SimulationError
from hmi.io.protocol import (
    FLAG_LOW_BATTERY,
    FLAG_RESET,
    FRAME_PERIOD_S,
    HEADER_LEN,
    MAX_WISPS,
    SAMPLE_RATE_HZ,
    SAMPLES_PER_PACKET,
    SENSOR_FRAME_LEN,
    SEQ_MODULO,
    SLOTS_PER_CHANNEL,
    encode_radio_payloads,
    frame_radio_payloads,
)
from hmi.simulator.motion import BodySegment, MotionScript, MotionTruth
from hmi.simulator.sensors import ChipSimulator, WispErrors, draw_wisp_errors

_DT_S = 1.0 / SAMPLE_RATE_HZ
BATTERY_FULL_V = 4.2
BATTERY_EMPTY_V = 3.3
BATTERY_LIFE_S = 17 * 3600.0  # the paper's 700 mAh cell lasts 17 hours
LOW_BATTERY_V = 3.45
RESET_FLAG_FRAMES = 20  # the reset flag stays set for the first second after power-up


@dataclass(frozen=True)
class SimulationSettings:
    """What to simulate; every random draw comes from ``seed``."""

    n_wisps: int = 15
    seed: int = 1
    packet_loss: float = 0.0
    """Probability that a radio packet is lost."""
    byte_error_rate: float = 0.0
    """Probability that a USB byte is replaced by another value."""
    clock_drift_ppm: float | None = None
    """Base-station crystal against the host clock; drawn (sd 20 ppm) when None."""
    start_frame: int | None = None
    """The network frame counter at the start; drawn when None (wraps at 65536)."""
    first_sensor_id: int = 1

    def __post_init__(self) -> None:
        if not 1 <= self.n_wisps <= MAX_WISPS:
            raise SimulationError(f"--wisps must be 1-{MAX_WISPS} (3 channels x 5 slots)")
        if not 0 <= self.packet_loss < 1 or not 0 <= self.byte_error_rate < 1:
            raise SimulationError("packet loss and byte error rate are fractions in [0, 1)")


@dataclass(frozen=True)
class SentPackets:
    """What the simulator sent in one step, one entry per packet (dropped ones included)."""

    sensor_id: np.ndarray
    """(m,) int sensor id."""
    frame: np.ndarray
    """(m,) int64 network frame number, not wrapped."""
    dropped: np.ndarray
    """(m,) bool lost on the radio: never reached the USB stream."""
    header_damaged: np.ndarray
    """(m,) bool a byte of the sync or header (first 10 bytes) was corrupted on USB."""
    body_damaged: np.ndarray
    """(m,) bool a byte after the header was corrupted on USB."""
    counts: np.ndarray
    """(m, 2, 9) uint16 the counts as sent."""


@dataclass(frozen=True)
class SimulationStep:
    """A run of TDMA frames: the USB bytes, when they are due, and the truth behind them."""

    data: bytes
    frame_bytes: list[bytes]
    """``data`` cut at the end of each frame's packets (one entry per frame)."""
    first_frame: int
    due_host_s: np.ndarray
    """(n_frames,) host seconds since the start at which each frame's bytes are sent."""
    sent: SentPackets
    truth: dict[int, MotionTruth] = field(default_factory=dict)
    """Per sensor id, the ground truth of the step's samples."""


def wisp_errors(seed: int, sensor_id: int) -> WispErrors:
    """The hidden errors of WISP ``sensor_id`` in the world of ``seed``: the same physical
    WISP in the streaming simulator and on every calibration rig."""
    return draw_wisp_errors(np.random.default_rng([seed, sensor_id, 0]))


class VirtualWisp:
    """One simulated sensor: motion in, counts out."""

    def __init__(self, sensor_id: int, channel: int, slot: int, errors: WispErrors,
                 motion: MotionScript, rng: np.random.Generator, battery_v: float):
        self.sensor_id, self.channel, self.slot = sensor_id, channel, slot
        self.errors = errors
        self.motion = motion
        self.battery_v0 = battery_v
        self._chips = [ChipSimulator(errors.acc, rng), ChipSimulator(errors.gyro, rng),
                       ChipSimulator(errors.mag, rng)]

    def sample(self, t_s: np.ndarray) -> tuple[np.ndarray, MotionTruth]:
        """Counts (n, 9) uint16 and truth at simulation times t_s (40 Hz apart)."""
        truth = self.motion.truth(t_s)
        acc = self._chips[0].counts(truth.acc_mps2, _DT_S)
        gyro = self._chips[1].counts(truth.gyro_dps, _DT_S)
        mag = self._chips[2].counts(truth.mag_ut, _DT_S)
        return np.hstack([acc, gyro, mag]), truth

    def battery_at(self, t_s: float) -> float:
        return max(self.battery_v0 - (BATTERY_FULL_V - BATTERY_EMPTY_V) * t_s / BATTERY_LIFE_S,
                   BATTERY_EMPTY_V)


class WispSystem:
    """Up to 15 WISPs, the radio and the base station, stepped one TDMA frame at a time."""

    def __init__(self, settings: SimulationSettings = SimulationSettings(),
                 motions: dict[int, MotionScript] | None = None):
        self.settings = settings
        rng = np.random.default_rng(settings.seed)
        self._radio_rng = np.random.default_rng(rng.integers(2**63))
        self._usb_rng = np.random.default_rng(rng.integers(2**63))
        drift = settings.clock_drift_ppm
        self.clock_drift_ppm = float(rng.normal(0, 20) if drift is None else drift)
        start = settings.start_frame
        self.start_frame = int(rng.integers(SEQ_MODULO) if start is None else start)
        self.wisps: list[VirtualWisp] = []
        motions = motions or {}
        for i in range(settings.n_wisps):
            sid = settings.first_sensor_id + i
            wisp_rng = np.random.default_rng([settings.seed, sid, 1])
            motion = motions.get(sid) or BodySegment(wisp_rng)
            self.wisps.append(VirtualWisp(
                sensor_id=sid, channel=i // SLOTS_PER_CHANNEL, slot=i % SLOTS_PER_CHANNEL,
                errors=wisp_errors(settings.seed, sid), motion=motion, rng=wisp_rng,
                battery_v=float(wisp_rng.uniform(3.9, BATTERY_FULL_V)),
            ))
        self.next_frame = self.start_frame

    def restart_frame_counter(self, frame: int) -> None:
        """The base station restarted (it is powered by USB): its frame counter jumps to
        ``frame`` while the simulation clock goes on."""
        shift = frame - self.next_frame
        self.next_frame += shift
        self.start_frame += shift

    @property
    def frame_period_host_s(self) -> float:
        return FRAME_PERIOD_S * (1.0 + self.clock_drift_ppm * 1e-6)

    def step(self, n_frames: int) -> SimulationStep:
        """Simulate the next n_frames TDMA frames."""
        f0 = self.next_frame
        frames = np.arange(f0, f0 + n_frames, dtype=np.int64)
        self.next_frame += n_frames
        k = frames - self.start_frame
        t_s = (k[:, None] * SAMPLES_PER_PACKET + np.arange(SAMPLES_PER_PACKET)).ravel() * _DT_S

        # per frame, WISPs in slot order then channel order: the order the base station forwards
        order = sorted(self.wisps, key=lambda w: (w.slot, w.channel))
        n_w = len(order)
        counts = np.empty((n_frames, n_w, SAMPLES_PER_PACKET, 9), dtype=np.uint16)
        status = np.empty((n_frames, n_w), dtype=np.uint8)
        truth = {}
        for j, wisp in enumerate(order):
            c, truth[wisp.sensor_id] = wisp.sample(t_s)
            counts[:, j] = c.reshape(n_frames, SAMPLES_PER_PACKET, 9)
            volts = np.array([wisp.battery_at(x) for x in k * FRAME_PERIOD_S])
            level = np.clip(np.round((volts - 3.0) / 0.04), 0, 31).astype(np.uint8)
            flags = np.where(k < RESET_FLAG_FRAMES, FLAG_RESET, 0) | np.where(
                volts < LOW_BATTERY_V, FLAG_LOW_BATTERY, 0)
            status[:, j] = (level << 3) | flags.astype(np.uint8)

        sensor_id = np.tile([w.sensor_id for w in order], n_frames)
        frame_of = np.repeat(frames, n_w)
        payloads = encode_radio_payloads(
            sensor_id, np.tile([w.channel for w in order], n_frames),
            np.tile([w.slot for w in order], n_frames), frame_of % SEQ_MODULO,
            status.ravel(), counts.reshape(-1, SAMPLES_PER_PACKET, 9),
        )
        dropped = self._radio_rng.random(len(payloads)) < self.settings.packet_loss
        kept = np.flatnonzero(~dropped)
        usb = np.frombuffer(frame_radio_payloads(payloads[kept]), dtype=np.uint8).copy()

        header_damaged = np.zeros(len(payloads), dtype=bool)
        body_damaged = np.zeros(len(payloads), dtype=bool)
        if self.settings.byte_error_rate > 0 and len(usb):
            hit = np.flatnonzero(self._usb_rng.random(len(usb)) < self.settings.byte_error_rate)
            usb[hit] ^= self._usb_rng.integers(1, 256, len(hit)).astype(np.uint8)
            packet, offset = np.divmod(hit, SENSOR_FRAME_LEN)
            header_damaged[kept[packet[offset < HEADER_LEN]]] = True
            body_damaged[kept[packet[offset >= HEADER_LEN]]] = True

        per_frame = np.bincount(np.repeat(np.arange(n_frames), n_w)[kept], minlength=n_frames)
        cuts = np.concatenate(([0], np.cumsum(per_frame) * SENSOR_FRAME_LEN))
        data = usb.tobytes()
        return SimulationStep(
            data=data,
            frame_bytes=[data[a:b] for a, b in zip(cuts[:-1], cuts[1:])],
            first_frame=f0,
            # a frame's packets go out during the next frame, the last slot 50 ms after it
            due_host_s=(k + 2) * self.frame_period_host_s,
            sent=SentPackets(
                sensor_id=sensor_id, frame=frame_of, dropped=dropped,
                header_damaged=header_damaged, body_damaged=body_damaged,
                counts=counts.reshape(-1, SAMPLES_PER_PACKET, 9),
            ),
            truth=truth,
        )

    def ground_truth_dict(self) -> dict:
        """The hidden parameters of every WISP (JSON-friendly)."""
        return {
            "start_frame": self.start_frame,
            "clock_drift_ppm": self.clock_drift_ppm,
            "wisps": {
                str(w.sensor_id): {"channel": w.channel, "slot": w.slot,
                                   "battery_v0": w.battery_v0, **w.errors.as_dict()}
                for w in self.wisps
            },
        }
