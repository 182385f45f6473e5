"""Session-long tracking of gesture amplitude: when a user tires, their gestures shrink,
and the thresholds follow them down - never below the caregiver's floor.

Per gesture, the baseline is the median peak rate of its first ``baseline_n`` accepted
performances; after that a running mean of recent peaks is compared with it. The factor
(recent / baseline, clipped to [floor, 1]) scales the binding's confidence and amplitude
thresholds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class FatigueTracker:
    """Follows the user's fatigue: the baseline is the median peak rate of the first five accepted
    performances, and the amplitude thresholds follow a running mean down to ``floor`` times
    their set value."""

    floor: float = 0.5
    enabled: bool = True
    baseline_n: int = 5
    smoothing: float = 0.3
    _first: dict[str, list[float]] = field(default_factory=dict)
    _recent: dict[str, float] = field(default_factory=dict)

    def observe(self, gesture: str, peak_dps: float) -> None:
        first = self._first.setdefault(gesture, [])
        if len(first) < self.baseline_n:
            first.append(peak_dps)
            self._recent[gesture] = float(np.median(first))
            return
        a = self.smoothing
        self._recent[gesture] = (1 - a) * self._recent[gesture] + a * peak_dps

    def factor(self, gesture: str) -> float:
        first = self._first.get(gesture, [])
        if not self.enabled or len(first) < self.baseline_n:
            return 1.0
        ratio = self._recent[gesture] / max(float(np.median(first)), 1e-6)
        return float(np.clip(ratio, self.floor, 1.0))
