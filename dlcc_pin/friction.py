"""Joint friction of the plant: viscous and smooth Coulomb, per paper coordinate.

    tau_f(v) = b v + f_c tanh(v / v_s)

with b the viscous coefficient [N m s/rad or N s/m], f_c the Coulomb friction [N m or N] and
v_s the smoothing speed [rad/s or m/s]: the sign function of Coulomb friction made smooth
(tanh, 76 % of f_c at v = v_s, 99.9 % at 4 v_s) so that the closed loop stays an ordinary
differential equation for RK4, with the derivative f_c / v_s at rest that the automatic step
then sees. Friction opposes motion: the motor's torque (within its envelope, paper Eq. 32-33)
drives ``M qddot + C + G + tau_f(qdot) = tau``, so friction takes torque from the motor. At
rest tau_f = 0 (no stiction: conservative for holding a payload still).

Coefficients come from the URDF's ``<dynamics damping="b" friction="f_c"/>`` (Pinocchio reads
both into ``model.damping`` and ``model.friction``), zero where absent, or from ``[motors]``
(:class:`~dlcc_pin.spec.MotorsSpec`: ``viscous_friction``, ``coulomb_friction``,
``friction_smoothing``). The base's own coordinates (x_f, y_f, theta0) have none: the base's
drive is :mod:`dlcc_pin.actuators`' matter.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .errors import ModelError

#: Default smoothing speed v_s of the Coulomb term [rad/s or m/s].
DEFAULT_SMOOTHING = 0.01


@dataclass(frozen=True)
class JointFriction:
    """Friction coefficients per paper coordinate (module docstring).

    Attributes:
        viscous: b per coordinate, (n,) [N m s/rad or N s/m], >= 0.
        coulomb: f_c per coordinate, (n,) [N m or N], >= 0.
        smoothing: v_s [rad/s or m/s], > 0.
        names: the coordinates' names (for messages and reports).
    """

    viscous: np.ndarray
    coulomb: np.ndarray
    smoothing: float = DEFAULT_SMOOTHING
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        b = np.asarray(self.viscous, dtype=float).copy()
        c = np.asarray(self.coulomb, dtype=float).copy()
        if b.shape != c.shape or b.ndim != 1:
            raise ModelError(f"friction: {b.shape} viscous but {c.shape} Coulomb coefficients")
        for label, arr in (("viscous", b), ("Coulomb", c)):
            if not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ModelError(f"friction: {label} coefficients must be finite and >= 0, "
                                 f"got {arr.tolist()}")
        if not (np.isfinite(self.smoothing) and self.smoothing > 0):
            raise ModelError(f"friction: the smoothing speed must be > 0, got {self.smoothing}")
        b.setflags(write=False)
        c.setflags(write=False)
        object.__setattr__(self, "viscous", b)
        object.__setattr__(self, "coulomb", c)
        object.__setattr__(self, "smoothing", float(self.smoothing))
        object.__setattr__(self, "names", tuple(self.names))

    @property
    def any(self) -> bool:
        """Some coordinate has friction."""
        return bool(np.any(self.viscous > 0) or np.any(self.coulomb > 0))

    def torque(self, v: np.ndarray) -> np.ndarray:
        """tau_f at rates ``v`` (..., n) [rad/s or m/s] -> (..., n) [N m or N]."""
        v = np.asarray(v, dtype=float)
        return self.viscous * v + self.coulomb * np.tanh(v / self.smoothing)

    def at(self, index) -> JointFriction:
        """The coefficients of the coordinates ``index`` (a list of indices)."""
        idx = list(index)
        return JointFriction(self.viscous[idx], self.coulomb[idx], self.smoothing,
                             tuple(self.names[i] for i in idx) if self.names else ())

    def terms(self, index) -> list[tuple[int, float, float]] | None:
        """``(position in index, b, f_c)`` for the coordinates of ``index`` that have friction
        (what the simulator's written-out stages add), None when none has."""
        out = [(k, float(self.viscous[i]), float(self.coulomb[i])) for k, i in enumerate(index)
               if self.viscous[i] > 0 or self.coulomb[i] > 0]
        return out or None

    def describe(self) -> dict:
        return {
            "model": "b v + f_c tanh(v / v_s)",
            "smoothing": self.smoothing,
            "viscous": dict(zip(self.names, self.viscous.tolist(), strict=False)),
            "coulomb": dict(zip(self.names, self.coulomb.tolist(), strict=False)),
        }

    @classmethod
    def from_robot(
        cls,
        robot,
        *,
        viscous: Mapping[str, float] | None = None,
        coulomb: Mapping[str, float] | None = None,
        smoothing: float = DEFAULT_SMOOTHING,
        urdf: bool = True,
    ) -> JointFriction:
        """The robot's friction per paper coordinate: the URDF's ``damping`` and ``friction``
        of each joint (``urdf``; else zero), overridden by ``viscous`` / ``coulomb`` by joint
        name. Raises :class:`~dlcc_pin.errors.ModelError` naming an unknown joint."""
        names = tuple(robot.coordinate_names)
        model = robot.model
        b = np.zeros(len(names))
        c = np.zeros(len(names))
        if urdf:
            for i, name in enumerate(names):
                if model.existJointName(name):
                    jm = model.joints[model.getJointId(name)]
                    if jm.nv == 1:
                        b[i] = float(model.damping[jm.idx_v])
                        c[i] = float(model.friction[jm.idx_v])
        for table, arr, what in ((viscous, b, "viscous_friction"), (coulomb, c,
                                                                     "coulomb_friction")):
            for name, value in (table or {}).items():
                if name not in names:
                    raise ModelError(
                        f"{what}: unknown joint {name!r}; valid: {', '.join(names)}"
                    )
                arr[names.index(name)] = float(value)
        return cls(b, c, smoothing, names)


__all__ = ["DEFAULT_SMOOTHING", "JointFriction"]
