"""Body frames: sensor-to-segment alignment, the neutral pose, anatomical and joint angles.

Every segment has a frame that means something for the body part (docs/fusion.md has the
pictures). Angles are intrinsic Z-Y-X rotations of the segment from its neutral pose, in
degrees, named per site; angular rates are in the same segment frame.

    head, shoulder, foot         wrist (hand), forearm         upper arm (hanging)
        Z up (crown)               Z up (back of the hand)        X down the arm
        |  X forward (nose)        |  X along the fingers         Y forward
        | /                        | /                            Z out to the side
        |/___ Y left               |/___ Y towards the thumb
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hmi.errors import HmiError
from hmi.fusion import quaternion
from hmi.fusion.sites import BodySite

_AXIS = {"X": 0, "Y": 1, "Z": 2}


@dataclass(frozen=True)
class SegmentAlignment:
    """``segment_to_sensor`` (3, 3): its columns are the segment's X, Y, Z axes written in
    the sensor frame."""

    site: BodySite
    segment_to_sensor: np.ndarray

    @classmethod
    def identity(cls, site: BodySite) -> "SegmentAlignment":
        """The sensor strapped on with its axes along the segment's."""
        return cls(site, np.eye(3))

    def to_dict(self) -> dict:
        return {"site": self.site.label, "segment_to_sensor": self.segment_to_sensor.tolist()}


def align_from_guided_step(site: BodySite, neutral_acc_mps2: np.ndarray,
                           move_gyro_dps: np.ndarray, move_axis: str) -> SegmentAlignment:
    """The short guided step: hold the neutral pose (accelerometer samples), then move
    along one named axis (gyroscope samples during the move, ``move_axis`` 'X', 'Y' or 'Z'
    of the segment, the move made in its positive sense). Gravity fixes the segment's up
    axis exactly; the move's rotation axis fixes the rest."""
    up_sensor = np.mean(neutral_acc_mps2, axis=0)
    if np.linalg.norm(up_sensor) < 5.0:
        raise HmiError("the neutral hold did not measure gravity: hold still in the neutral "
                       "pose and try again")
    up_sensor /= np.linalg.norm(up_sensor)
    w = np.asarray(move_gyro_dps, dtype=float)
    if len(w) < 10 or np.sqrt(np.mean(np.sum(w**2, axis=1))) < 10.0:
        raise HmiError(f"too little movement to find the {move_axis} axis: move further, "
                       "along that axis only")
    axis = np.linalg.eigh(w.T @ w)[1][:, -1]
    # the positive sense: the move went out in its positive direction (then came back)
    excursion = np.cumsum(w @ axis)
    if excursion[np.argmax(np.abs(excursion))] < 0:
        axis = -axis
    up_index, up_sign = _AXIS[site.up_axis[1]], 1.0 if site.up_axis[0] == "+" else -1.0
    move_index = _AXIS[move_axis]
    if move_index == up_index:
        raise HmiError(f"the guided move must be about another axis than {site.up_axis[1]}, "
                       "which gravity already gives")
    columns = [None, None, None]
    columns[up_index] = up_sign * up_sensor
    moved = axis - (axis @ columns[up_index]) * columns[up_index]
    if np.linalg.norm(moved) < 0.5:
        raise HmiError("the move turned about the vertical, not the named axis: start from "
                       "the neutral pose and move along the named axis")
    columns[move_index] = moved / np.linalg.norm(moved)
    third = 3 - up_index - move_index
    # right-handed: X = Y x Z, Y = Z x X, Z = X x Y
    a, b = (third + 1) % 3, (third + 2) % 3
    columns[third] = np.cross(columns[a], columns[b])
    return SegmentAlignment(site, np.column_stack(columns))


class AnatomicalAngles:
    """Angles of one segment relative to its neutral pose; re-capture the neutral any time."""

    def __init__(self, alignment: SegmentAlignment):
        self.alignment = alignment
        self._neutral: Rotation | None = None
        self._to_sensor = quaternion.from_rotation(
            Rotation.from_matrix(alignment.segment_to_sensor))[0]
        self._to_neutral: np.ndarray | None = None
        """(4, 4): sensor quaternion -> the segment's rotation from its neutral pose."""

    @property
    def names(self) -> tuple[str, str, str]:
        return self.alignment.site.angle_names

    def segment_rotation(self, q_wxyz: np.ndarray) -> Rotation:
        """Segment to earth."""
        return quaternion.to_rotation(self.segment_q_wxyz(q_wxyz))

    def segment_q_wxyz(self, q_wxyz: np.ndarray) -> np.ndarray:
        """(n, 4) segment to earth, (w, x, y, z)."""
        return quaternion.multiply(np.asarray(q_wxyz), self._to_sensor)

    @property
    def has_neutral(self) -> bool:
        return self._neutral is not None

    def capture_neutral(self, q_wxyz: np.ndarray) -> None:
        """The neutral pose: the mean orientation of the given samples (a still hold)."""
        self._neutral = self.segment_rotation(q_wxyz).mean()
        neutral_inv = quaternion.conjugate(quaternion.from_rotation(self._neutral)[0])
        self._to_neutral = quaternion.left_matrix(neutral_inv) @ quaternion.right_matrix(self._to_sensor)

    def angles_deg(self, q_wxyz: np.ndarray) -> np.ndarray:
        """(n, 3) angles about Z, Y, X (names in ``names``), degrees."""
        if self._neutral is None:
            raise HmiError("no neutral pose yet: hold the neutral pose and capture it first")
        return quaternion.euler_zyx_deg(np.asarray(q_wxyz) @ self._to_neutral.T)

    def rates_dps(self, gyro_dps: np.ndarray) -> np.ndarray:
        """(n, 3) angular rate in the segment frame (X, Y, Z), deg/s."""
        return np.asarray(gyro_dps) @ self.alignment.segment_to_sensor


def joint_angles_deg(proximal: AnatomicalAngles, q_proximal: np.ndarray,
                     distal: AnatomicalAngles, q_distal: np.ndarray,
                     neutral_rows: slice = slice(0, 40), order: str = "YZX") -> np.ndarray:
    """(n, 3) angles of the distal segment in the proximal one, relative to their relation
    in the neutral rows (e.g. the arm straight), intrinsic in ``order``. The default puts
    the hinge first (about Y, unlimited, then Z and X, each within +-90 degrees): for upper
    arm -> forearm aligned with a flexion move about Y, column 0 is the elbow's flexion,
    correct beyond 90 degrees too."""
    rel = proximal.segment_rotation(q_proximal).inv() * distal.segment_rotation(q_distal)
    neutral = rel[neutral_rows].mean()
    return np.degrees((neutral.inv() * rel).as_euler(order))


@dataclass(frozen=True)
class AngleBlock:
    """One sensor's angle stream: what the recogniser and the pointer read."""

    sensor_id: int
    site: BodySite
    t_s: np.ndarray
    """(n,) float64 sensor clock, seconds."""
    host_t_s: np.ndarray
    q_wxyz: np.ndarray
    """(n, 4) sensor to earth (NWU)."""
    angles_deg: np.ndarray
    """(n, 3) about the segment's Z, Y, X from neutral (names: site.angle_names)."""
    rates_dps: np.ndarray
    """(n, 3) angular rate in the segment frame (X, Y, Z), deg/s."""
    flags: np.ndarray
    """(n,) uint8 FLAG_* bits of the orientation."""
    rate_hz: float
    """The sensor's nominal sample rate, Hz."""

    def __post_init__(self) -> None:
        n = len(self.t_s)
        for name, want in (("host_t_s", (n,)), ("q_wxyz", (n, 4)), ("angles_deg", (n, 3)),
                           ("rates_dps", (n, 3)), ("flags", (n,))):
            if getattr(self, name).shape != want:
                raise ValueError(f"AngleBlock.{name} must have shape {want}")


class AngleStage:
    """The live angle stage: per sensor alignment and neutral pose. The neutral is taken
    from the first second of the stream (documented: the session starts in the neutral
    pose) and can be captured again at any time with :meth:`recapture_neutral`."""

    def __init__(self, alignments: dict[int, SegmentAlignment], neutral_s: float = 1.0):
        self._angles = {sid: AnatomicalAngles(a) for sid, a in alignments.items()}
        self._neutral_s = neutral_s
        self._pending: dict[int, list[np.ndarray]] = {}
        self._pending_s: dict[int, float] = {}
        self._recapture: set[int] = set()

    def recapture_neutral(self, sensor_id: int | None = None) -> None:
        """The next ``neutral_s`` of samples become the neutral pose (all sensors if None)."""
        self._recapture |= set(self._angles) if sensor_id is None else {sensor_id}

    def process(self, block) -> AngleBlock | None:
        """OrientationBlock in; None until the sensor's neutral pose is known."""
        angles = self._angles.get(block.sensor_id)
        if angles is None:
            angles = self._angles[block.sensor_id] = AnatomicalAngles(
                SegmentAlignment.identity(BodySite.SENSOR))
        sid = block.sensor_id
        if not angles.has_neutral or sid in self._recapture:
            pending = self._pending.setdefault(sid, [])
            pending.append(block.q_wxyz)
            first = self._pending_s.setdefault(sid, float(block.t_s[0]) if len(block.t_s) else 0.0)
            if len(block.t_s) and block.t_s[-1] - first >= self._neutral_s:
                angles.capture_neutral(np.vstack(pending))
                self._pending.pop(sid)
                self._pending_s.pop(sid)
                self._recapture.discard(sid)
            if not angles.has_neutral:
                return None
        return AngleBlock(sid, angles.alignment.site, block.t_s, block.host_t_s, block.q_wxyz,
                          angles.angles_deg(block.q_wxyz), angles.rates_dps(block.gyro_dps),
                          block.flags, block.rate_hz)
