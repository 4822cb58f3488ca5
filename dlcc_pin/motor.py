"""DC-motor torque-speed envelope (paper Eq. 32) and the clipping of commanded torques (Eq. 33).

For a joint with stall torque tau_s [N m] and no-load speed omega_nl [rad/s], both at the joint
(after the gear), the admissible torque at joint rate qdot is

    tau_max(qdot) = tau_s - (tau_s / omega_nl) qdot,
    tau_min(qdot) = -tau_s - (tau_s / omega_nl) qdot.

With an optional gear ratio N and motor-side data (``motor_side=True``): tau_s,joint = N tau_s,motor
and omega_nl,joint = omega_nl,motor / N (an ideal, lossless gear; efficiency is a parameter).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import ModelError


@dataclass(frozen=True)
class MotorEnvelope:
    """Torque-speed lines of the motors driving the non-redundant joints.

    Attributes:
        stall_torque: tau_s per joint [N m], joint side, > 0.
        no_load_speed: omega_nl per joint [rad/s], joint side, > 0.
        names: joint names (for messages and reports).
    """

    stall_torque: np.ndarray
    no_load_speed: np.ndarray
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        ts = np.atleast_1d(np.asarray(self.stall_torque, dtype=float))
        wn = np.atleast_1d(np.asarray(self.no_load_speed, dtype=float))
        if ts.shape != wn.shape:
            raise ModelError(f"motor data: {ts.size} stall torques but {wn.size} no-load speeds")
        for label, arr in (("stall_torque", ts), ("no_load_speed", wn)):
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                raise ModelError(f"motor data: {label} must be finite and > 0, got {arr}")
        names = tuple(self.names) or tuple(f"joint{i + 1}" for i in range(ts.size))
        if len(names) != ts.size:
            raise ModelError(f"motor data: {ts.size} motors but {len(names)} names")
        object.__setattr__(self, "stall_torque", ts)
        object.__setattr__(self, "no_load_speed", wn)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "_slope", ts / wn)

    @classmethod
    def from_gear(
        cls,
        motor_stall_torque: Sequence[float],
        motor_no_load_speed: Sequence[float],
        gear_ratio: Sequence[float] | float = 1.0,
        efficiency: float = 1.0,
        names: Sequence[str] = (),
    ) -> MotorEnvelope:
        """Envelope at the joints from motor-side data through gears of ratio N (>= 1)."""
        N = np.broadcast_to(np.asarray(gear_ratio, dtype=float), np.shape(motor_stall_torque))
        if np.any(N <= 0) or not 0 < efficiency <= 1:
            raise ModelError(
                f"gear ratio must be > 0 and efficiency in (0, 1], got {N}, {efficiency}"
            )
        return cls(
            np.asarray(motor_stall_torque, float) * N * efficiency,
            np.asarray(motor_no_load_speed, float) / N,
            tuple(names),
        )

    @property
    def size(self) -> int:
        return int(self.stall_torque.size)

    def limits(self, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(tau_min, tau_max) at joint rates ``qdot`` [rad/s] (paper Eq. 32); broadcasts."""
        shift = self._slope * np.asarray(qdot, dtype=float)
        return -self.stall_torque - shift, self.stall_torque - shift

    def clip(self, u: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Applied torque: the command clipped to the envelope (paper Eq. 33)."""
        lo, hi = self.limits(qdot)
        return np.minimum(np.maximum(u, lo), hi)

    def margin(self, u: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Signed margin to the envelope [N m]: >= 0 inside, < 0 outside; broadcasts."""
        lo, hi = self.limits(qdot)
        return np.minimum(np.asarray(u) - lo, hi - np.asarray(u))

    def to_dict(self) -> dict:
        return {
            "names": list(self.names),
            "stall_torque_Nm": self.stall_torque.tolist(),
            "no_load_speed_rad_s": self.no_load_speed.tolist(),
        }


__all__ = ["MotorEnvelope"]
