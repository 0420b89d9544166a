"""Road grade from a barometer against the method's own distance, through GPS outages.

GPS altitude is gone in an outage and, where present, wanders by metres (grade.py);
a phone's barometer keeps measuring, steady to a decimetre over a minute. The grade
at epoch k is the barometric height gained over the last `window_m` of distance,
divided by that distance: (h_k - h_j) / (s_k - s_j), with j the latest epoch at
least `window_m` behind. The distance s is the method's own (its speed integrated),
so the rule works the same with GPS and without it.

- 40 m. Barometric height is quantised and noisy at about 0.1 m: over 40 m that is
  0.25 % of grade (0.025 m/s^2, under 1 km/h of error over a 30 s outage), while
  a 40 m window still follows an urban hill (the iPhone drives climb and fall
  3 m over 100-200 m).
- Slow or standing: where the last `window_m` took more than `max_epochs`, the
  grade is held: the car has not moved enough to tell (and a standing car's
  barometer drifts with the weather and the ventilation).
- The result is clipped to +-`max_grade` (15 %): no road is steeper, and the
  barometer jumps when a door or window opens.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field


@dataclass(frozen=True)
class BaroGradeParams:
    window_m: float = 40.0
    max_epochs: int = 30
    max_grade: float = 0.15


@dataclass
class BaroGrade:
    """The tracker's state: recent (distance, height) pairs and the grade it last found.

    Small and copyable, so it travels inside a method's snapshot.
    """

    params: BaroGradeParams = field(default_factory=BaroGradeParams)
    distance_m: float = 0.0
    grade: float = 0.0
    history: deque = field(default_factory=deque)

    def update(self, step_m: float, height_m: float) -> float:
        """Advance by `step_m` of travel to a barometric height; the grade (rise over run)."""
        p = self.params
        self.distance_m += max(step_m, 0.0)
        if not math.isfinite(height_m):
            return self.grade
        history = self.history
        history.append((self.distance_m, height_m))
        while len(history) > p.max_epochs:
            history.popleft()
        # the latest pair at least window_m behind
        behind = None
        for distance, height in reversed(history):
            if self.distance_m - distance >= p.window_m:
                behind = (distance, height)
                break
        if behind is not None:
            run_m = self.distance_m - behind[0]
            grade = (height_m - behind[1]) / run_m
            self.grade = min(max(grade, -p.max_grade), p.max_grade)
        return self.grade
