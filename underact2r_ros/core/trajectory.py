"""What a run leaves behind: the sampled trajectory and the prediction (outcome + trajectory).

Times in s, angles in rad, velocities in rad/s, torques in N·m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from underact2r_ros.core.model import ArmParams, forward_kinematics
from underact2r_ros.core.outcome import Outcome


@dataclass
class Trajectory:
    """A sampled run. t (N,) s; tau (N,) N·m held from t[k] to t[k+1];
    x (N, 4) [q1, q2, dq1, dq2] rad, rad/s at t[k]; stage (N,) names after the update at t[k]."""

    t: np.ndarray
    tau: np.ndarray
    x: np.ndarray
    stage: list[str]

    def thinned(self, max_rows: int) -> Trajectory:
        """Every k-th row (k = ceil(N / max_rows)) and the last: at most max_rows + 1 rows."""
        n = len(self.t)
        if n <= max_rows:
            return self
        rows = list(range(0, n, math.ceil(n / max_rows)))
        if rows[-1] != n - 1:
            rows.append(n - 1)
        return Trajectory(self.t[rows], self.tau[rows], self.x[rows], [self.stage[k] for k in rows])

    def end_effector(self, arm: ArmParams) -> np.ndarray:
        """(N, 2) end-effector positions, m."""
        return np.array([forward_kinematics(arm, q1, q2) for q1, q2 in self.x[:, :2]])


@dataclass
class Prediction:
    outcome: Outcome
    trajectory: Trajectory
