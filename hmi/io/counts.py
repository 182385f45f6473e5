"""How wide a sensor's raw counts are and whether they are signed: where zero sits and where
the converter clips. The WISP's are unsigned 12-bit (zero near 2048, clipped at 0 and 4095); a
game controller's and most MEMS chips' signed 16-bit; a CSV recording says with ``--bits N``
(unsigned unless ``--signed``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CountFormat:
    """A raw count's width in bits and its sign."""

    bits: int = 12
    signed: bool = False

    def __post_init__(self) -> None:
        if not 8 <= self.bits <= 32:
            raise ValueError("counts are 8 to 32 bits wide")

    @property
    def min(self) -> int:
        return -(1 << (self.bits - 1)) if self.signed else 0

    @property
    def max(self) -> int:
        return (1 << (self.bits - 1)) - 1 if self.signed else (1 << self.bits) - 1

    @property
    def zero(self) -> float:
        """Where a zero reading sits: 0, or mid-scale for unsigned counts."""
        return 0.0 if self.signed else float(1 << (self.bits - 1))

    def describe(self) -> str:
        return f"{self.bits}-bit {'signed' if self.signed else 'unsigned'}"

    def to_dict(self) -> dict:
        return {"bits": self.bits, "signed": self.signed}

    @classmethod
    def from_dict(cls, d: dict | None) -> "CountFormat":
        return cls(int(d["bits"]), bool(d["signed"])) if d else WISP_COUNTS


WISP_COUNTS = CountFormat(12, False)
HID_COUNTS = CountFormat(16, True)
SI_COUNTS = CountFormat(32, True)
"""Values a device calibrated itself (a phone's), travelling as counts of fixed resolution:
no converter's limits to clip at within reach."""
