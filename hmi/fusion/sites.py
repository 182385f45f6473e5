"""Where a WISP sits on the body, and the names of its segment's angles (hmi.fusion.body has the
frames and the angles themselves). Apart from them so that a command's arguments can name the
sites without SciPy's import (0.33 s of `hmi`'s start)."""

from __future__ import annotations

from enum import Enum

from hmi.errors import HmiError


class BodySite(Enum):
    """Where a WISP sits, and what its segment's axes and angles are.

    value: (angle names about Z, Y, X; the segment axis that points up in the neutral pose)"""

    SENSOR = ("sensor", ("yaw", "pitch", "roll"), "+Z")
    """No body site: the sensor's own axes."""
    HEAD = ("head", ("turn", "nod", "tilt"), "+Z")
    """turn: left +; nod: chin down +; tilt: right ear down +."""
    SHOULDER = ("shoulder", ("turn", "shrug", "tilt"), "+Z")
    """The chin/shoulder site for shrugs: shrug is the lift about the left-right axis."""
    WRIST = ("wrist", ("deviation", "flexion", "rotation"), "+Z")
    """Hand, palm down in neutral: deviation towards the thumb +; flexion palm-wards +;
    rotation (pronation/supination) thumb up +."""
    FOREARM = ("forearm", ("swing", "lift", "rotation"), "+Z")
    UPPER_ARM = ("upper_arm", ("abduction", "flexion", "rotation"), "-X")
    """Hanging in neutral (X points down the arm)."""
    FOOT = ("foot", ("turn", "pitch", "roll"), "+Z")
    """On the instep: X along the foot (toes), Y left, Z up; pitch toes down +."""
    SHANK = ("shank", ("turn", "swing", "roll"), "+Z")
    """On the front of the shin: Z up along the shank, X forward, Y left; swing: the foot
    end backwards + (about Y, as pitch is for the foot)."""

    @property
    def label(self) -> str:
        return self.value[0]

    @property
    def angle_names(self) -> tuple[str, str, str]:
        return self.value[1]

    @property
    def up_axis(self) -> str:
        return self.value[2]

    @classmethod
    def named(cls, name: str) -> "BodySite":
        for site in cls:
            if site.label == name:
                return site
        raise HmiError(f"unknown body site {name!r}: choose one of "
                       f"{', '.join(s.label for s in cls)}")
