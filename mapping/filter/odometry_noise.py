"""The log's odometry noise, learned online from the consecutive matches that pass the strict verdict (issue 18).

The motion model's sigmas (``pose_graph.odom_*``) are one configuration for every robot, but a robot's odometry is
not: fr-clinic's wheel odometry is within centimetres and a twentieth of a degree of the truth per metre, Intel's is
degrees off after a turn. A consecutive match that passed the loop-closure verdict (high fitness, well conditioned)
is reliable, so its difference from the odometry guess measures that log's odometry error. Each such residual is
normalised per axis by the motion model's sigma for that edge (which grows per metre travelled and per radian
turned), and the robust scale of the normalised residuals (1.4826 × their median absolute value: a Gaussian's sigma,
insensitive to the few wrong strict matches; about zero, so a systematic bias such as Intel's heading drift counts
as noise) times the edge's model sigma is the learned sigma, floored. Until ``min_count`` residuals are in, the
learned sigmas are ``None`` and the caller keeps the configured motion model (the prior).
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mapping.geometry import wrap_angle

FloatArray = NDArray[np.float64]
MAD_TO_SIGMA = 1.4826  # a Gaussian's sigma over its median absolute deviation
WINDOW = 400  # the most recent strict residuals kept (the estimate follows a log whose floor changes)
FLOOR = np.array([0.005, 0.005, np.radians(0.1)])  # m, m, rad: the smallest learned sigma (a match's own noise)


class OdometryNoise:
    """A running robust estimate of the odometry's noise, relative to the motion model, per axis (x, y, θ)."""

    def __init__(self, min_count: int) -> None:
        self.min_count = min_count
        self._ratios: deque[FloatArray] = deque(maxlen=WINDOW)

    def observe(self, match: ArrayLike, guess: ArrayLike, model_sigmas: ArrayLike) -> None:
        """Add one strict match's residual ``match − guess`` (the angle wrapped) over the edge's motion-model
        ``model_sigmas``."""
        d = np.asarray(match, dtype=float).reshape(3) - np.asarray(guess, dtype=float).reshape(3)
        d[2] = float(wrap_angle(d[2]))
        self._ratios.append(np.abs(d) / np.asarray(model_sigmas, dtype=float).reshape(3))

    @property
    def count(self) -> int:
        """Residuals held."""
        return len(self._ratios)

    def scale(self) -> FloatArray | None:
        """Per axis, the learned sigma over the motion model's (1.4826 × median of the normalised residuals);
        ``None`` before ``min_count`` residuals."""
        if len(self._ratios) < self.min_count:
            return None
        return MAD_TO_SIGMA * np.median(np.asarray(self._ratios), axis=0)

    def sigmas(self, model_sigmas: ArrayLike) -> FloatArray | None:
        """An edge's learned sigmas ``(σx, σy, σθ)``: its motion-model sigmas times :meth:`scale`, at least
        ``FLOOR``; ``None`` before ``min_count`` residuals (keep the motion model)."""
        s = self.scale()
        if s is None:
            return None
        return np.maximum(np.asarray(model_sigmas, dtype=float).reshape(3) * s, FLOOR)
