"""DC-motor torque-speed envelope (paper Eq. 32) and the clipping of commanded torques (Eq. 33).

For a joint with stall torque tau_s [N m] and no-load speed omega_nl [rad/s], both at the joint
(after the gear), the admissible torque at joint rate qdot is

    tau_max(qdot) = tau_s - (tau_s / omega_nl) qdot,
    tau_min(qdot) = -tau_s - (tau_s / omega_nl) qdot.

With an optional gear ratio N and motor-side data (``motor_side=True``): tau_s,joint = N tau_s,motor
and omega_nl,joint = omega_nl,motor / N (an ideal, lossless gear; efficiency is a parameter).

A drive also stops at its peak current: with a peak torque tau_p (optional, ``peak_torque``) the
envelope is further capped, ``tau_min >= -tau_p`` and ``tau_max <= tau_p``. Eq. 32 alone lets
the available torque grow without bound in the braking quadrant (a joint driven backwards,
``qdot * tau < 0``); a real drive does not give more than its peak there. Without a peak the
envelope is the paper's line exactly (the cap is +inf). At rates beyond the no-load speed the
two caps can cross (``tau_max < -tau_p``); :meth:`MotorEnvelope.clip` then gives ``tau_max``.

From a URDF (:meth:`MotorEnvelope.from_urdf`): a joint's ``<limit effort>`` is read as its stall
torque tau_s (the torque available at rest) and its ``<limit velocity>`` as its no-load speed
omega_nl, so the available torque falls linearly with the joint rate and reaches zero at the URDF
velocity limit: tau_max(qdot) = effort (1 - qdot / velocity). The URDF's effort is a *maximum*
(the largest |torque| the joint may be given), so it is also the peak torque: a motor read from a
URDF never delivers more than its effort, in the braking quadrant either (tau_p = tau_s =
effort x gear ratio). A URDF velocity limit is usually a rated speed rather than a no-load speed,
so this reading is conservative near that speed; give ``[motors]`` data when the motors are
known. :func:`placeholder_limits` flags URDFs whose limits are obviously placeholders (the same
effort and velocity on every joint).

A rated (safety) figure below the motor's: :meth:`MotorEnvelope.scaled` multiplies the whole
envelope by a fraction f in (0, 1] (``[motors] torque_fraction``): stall and peak torque both
times f, the no-load speed unchanged, so tau_min and tau_max are f times the full motor's at every
rate. At rest a motor gives at most :attr:`MotorEnvelope.rest_torque` = min(tau_s, tau_p).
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
        peak_torque: tau_p per joint [N m], joint side, > 0 (+inf: no cap, the paper's
            Eq. 32 alone); None for no cap on any joint (stored as +inf).
    """

    stall_torque: np.ndarray
    no_load_speed: np.ndarray
    names: tuple[str, ...] = ()
    peak_torque: np.ndarray | None = None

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
        if self.peak_torque is None:
            peak = np.full(ts.shape, np.inf)
        else:
            peak = np.broadcast_to(np.asarray(self.peak_torque, dtype=float), ts.shape).copy()
        if np.any(np.isnan(peak)) or np.any(peak <= 0):
            raise ModelError(f"motor data: peak_torque must be > 0 (or inf), got {peak}")
        object.__setattr__(self, "peak_torque", peak)

    @classmethod
    def from_gear(
        cls,
        motor_stall_torque: Sequence[float],
        motor_no_load_speed: Sequence[float],
        gear_ratio: Sequence[float] | float = 1.0,
        efficiency: float = 1.0,
        names: Sequence[str] = (),
        peak_torque: Sequence[float] | float | None = None,
    ) -> MotorEnvelope:
        """Envelope at the joints from motor-side data through gears of ratio N (>= 1): stall
        torque tau_s N eta [N m], no-load speed omega_nl / N [rad/s] and, when given, peak torque
        ``peak_torque`` N eta [N m] (motor side like the stall torque; None: no cap)."""
        N = np.broadcast_to(np.asarray(gear_ratio, dtype=float), np.shape(motor_stall_torque))
        if np.any(N <= 0) or not 0 < efficiency <= 1:
            raise ModelError(
                f"gear ratio must be > 0 and efficiency in (0, 1], got {N}, {efficiency}"
            )
        peak = None
        if peak_torque is not None:
            peak = np.broadcast_to(np.asarray(peak_torque, dtype=float), N.shape) * N * efficiency
        return cls(
            np.asarray(motor_stall_torque, float) * N * efficiency,
            np.asarray(motor_no_load_speed, float) / N,
            tuple(names),
            peak,
        )

    @classmethod
    def from_urdf(cls, robot, names: Sequence[str], gear_ratio: float = 1.0) -> MotorEnvelope:
        """Envelope of joints ``names`` from the URDF limits of ``robot`` (module docstring):
        stall torque = peak torque = effort x gear_ratio [N m] (the effort is a maximum, braking
        included), no-load speed = velocity / gear_ratio [rad/s].

        Raises:
            ModelError: a joint without a usable (finite, > 0) effort or velocity limit.
        """
        idx = [robot.index(n) for n in names]
        eff = robot.effort_limits()[idx]
        vel = robot.velocity_limits()[idx]
        for n, e, v in zip(names, eff, vel, strict=True):
            if not (np.isfinite(e) and e > 0 and np.isfinite(v) and v > 0):
                raise ModelError(
                    f"joint {n!r} has no usable URDF limits (effort {e}, velocity {v}); give "
                    "[motors] stall_torque and no_load_speed"
                )
        return cls.from_gear(eff, vel, gear_ratio, names=names, peak_torque=eff)

    @property
    def slope(self) -> np.ndarray:
        """tau_s / omega_nl per joint [N m s / rad]: how fast the envelope shifts with the rate."""
        return self._slope

    @property
    def size(self) -> int:
        return int(self.stall_torque.size)

    @property
    def rest_torque(self) -> np.ndarray:
        """The largest |torque| [N m] each motor gives at zero speed: min(tau_s, tau_p)."""
        return np.minimum(self.stall_torque, self.peak_torque)

    def scaled(self, fraction: Sequence[float] | float) -> MotorEnvelope:
        """The envelope times ``fraction`` f in (0, 1] per joint (or one for all): stall and
        peak torque times f, the no-load speed kept, so tau_min and tau_max are f times these at
        every rate (a rated or safety figure below the motor's, module docstring).

        Raises:
            ModelError: a fraction outside (0, 1] or of the wrong length.
        """
        f = np.asarray(fraction, dtype=float)
        if f.ndim > 1 or (f.ndim == 1 and f.size != self.size):
            raise ModelError(f"motor data: {f.size} torque fractions for {self.size} motors")
        if not (np.all(np.isfinite(f)) and np.all(f > 0) and np.all(f <= 1)):
            raise ModelError(f"motor data: torque fraction must be in (0, 1], got {f}")
        f = np.broadcast_to(f, self.stall_torque.shape)
        return MotorEnvelope(self.stall_torque * f, self.no_load_speed.copy(), self.names,
                             self.peak_torque * f)

    @property
    def has_peak(self) -> bool:
        """Whether any joint's envelope is capped by a finite peak torque."""
        return bool(np.any(np.isfinite(self.peak_torque)))

    def limits(self, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(tau_min, tau_max) at joint rates ``qdot`` [rad/s] (paper Eq. 32, capped at
        +-``peak_torque``); broadcasts."""
        shift = self._slope * np.asarray(qdot, dtype=float)
        peak = self.peak_torque
        return np.maximum(-self.stall_torque - shift, -peak), np.minimum(
            self.stall_torque - shift, peak
        )

    def clip(self, u: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Applied torque: the command clipped to the envelope (paper Eq. 33)."""
        lo, hi = self.limits(qdot)
        return np.minimum(np.maximum(u, lo), hi)



def placeholder_limits(
    names: Sequence[str], effort: Sequence[float], velocity: Sequence[float]
) -> str | None:
    """A warning when URDF limits look like placeholders: three or more joints that all have
    the same effort [N m] and the same velocity [rad/s] (real arms have smaller wrist motors).
    Returns None when the values look real."""
    e = np.asarray(effort, dtype=float)
    v = np.asarray(velocity, dtype=float)
    if len(names) < 3 or not (np.all(e == e[0]) and np.all(v == v[0])):
        return None
    return (
        f"the URDF gives every joint ({', '.join(names)}) the same effort {e[0]:g} N m and "
        f"velocity {v[0]:g} rad/s: these look like placeholders, not motor data; give "
        "[motors] stall_torque and no_load_speed for a meaningful DLCC"
    )


__all__ = ["MotorEnvelope", "placeholder_limits"]
