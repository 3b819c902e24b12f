"""A guided pull: a handle's spring target travels from where the point is to a goal, smoothly.

*Bring the hand to an area* uses it: the hand's handle target moves along the straight line
from the hand to the area's centre with a smooth-step profile (zero speed at both ends), and
then stays at the goal until the arm is still. Nothing sets a joint: the capped spring of
:mod:`flexirob_core.cell.interaction_force` pulls the hand, the arm follows in gravity
compensation, exactly as when a person drags it. The elbow is not pulled: shaping the posture
is left to the person.

    s(τ) = 3τ² − 2τ³,  τ = clip((t − t₀) / T, 0, 1),  target(t) = p₀ + s(τ) (p_goal − p₀)

with T = max(T_min, 1.5 ‖p_goal − p₀‖ / v) (v in m/s: the mean speed is v / 1.5, the peak
v). Units: m, s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexirob_core.errors import GuidedPullError


@dataclass(frozen=True)
class GuidedPull:
    """See the module docstring. ``start``, ``goal``: points (3,) m; ``t0``: start time s;
    ``speed``: peak speed m/s; ``timeout``: the pull gives up this long after ``t0`` (s);
    ``tolerance``: the goal is reached within this distance (m)."""

    start: np.ndarray
    goal: np.ndarray
    t0: float
    speed: float = 0.2
    timeout: float = 12.0
    tolerance: float = 0.01
    min_duration: float = 0.5

    def __post_init__(self) -> None:
        for name in ("start", "goal"):
            v = np.asarray(getattr(self, name), float).reshape(3)
            if not np.all(np.isfinite(v)):
                raise GuidedPullError(f"guided pull: {name} must be a finite point, got {v}")
            object.__setattr__(self, name, v)
        if not (0.01 <= self.speed <= 1.0):
            raise GuidedPullError(f"guided pull: speed must be in [0.01, 1] m/s, got {self.speed}")
        if not (np.isfinite(self.t0) and 0.0 < self.timeout <= 120.0):
            raise GuidedPullError(f"guided pull: t0 finite and timeout in (0, 120] s, got {self.t0}, {self.timeout}")

    @property
    def duration(self) -> float:
        """T: the time the target takes from start to goal, s."""
        return max(self.min_duration, 1.5 * float(np.linalg.norm(self.goal - self.start)) / self.speed)

    def target(self, t: float) -> np.ndarray:
        """The handle's target at time t (s), m."""
        tau = min(1.0, max(0.0, (t - self.t0) / self.duration))
        s = tau * tau * (3.0 - 2.0 * tau)
        return self.start + s * (self.goal - self.start)

    def arrived(self, t: float, point: np.ndarray, still: bool) -> bool:
        """True once the target is at the goal, the point within ``tolerance`` of it and the arm
        ``still``: the spring can let go without the arm coasting on."""
        near = float(np.linalg.norm(np.asarray(point, float) - self.goal)) <= self.tolerance
        return t - self.t0 >= self.duration and near and still

    def timed_out(self, t: float) -> bool:
        """True ``timeout`` s after the start (the arm is stuck, e.g. against an obstacle)."""
        return t - self.t0 >= self.timeout
