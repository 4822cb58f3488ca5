"""The package's exceptions: one hierarchy rooted in :class:`DlccError`.

Every error subclasses a built-in too (``ValueError``, ``KeyError``, ``RuntimeError``,
``FileNotFoundError``) so that callers can catch generically, and carries the values that caused
it as attributes, so that a script can react without parsing the message.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any


class DlccError(Exception):
    """Root of every error raised on purpose by dlcc_pin.

    ``where`` says where the error happened when a caller knows more than the raiser (e.g. the
    scenario file and field whose value failed deep inside); it is printed in front of the
    message, which itself (``args``) is never rewritten. Set it with :meth:`located`.
    """

    where: str = ""

    def located(self, where: str) -> DlccError:
        """Put ``where`` (e.g. ``"planar.toml: [robot.ee_frame] "``) in front of what ``str``
        prints, outside any location already given; returns the same exception (type,
        attributes and message kept) for ``raise``."""
        self.where = where + self.where
        return self

    def __str__(self) -> str:
        return self.where + super().__str__()

    def __reduce__(self):
        # rebuilt from args and attributes, not by calling __init__ again (whose signature
        # differs per class): errors cross process boundaries pickled (dask workers)
        return (_restore_error, (type(self), self.args, self.__dict__))


def _restore_error(cls: type, args: tuple, state: dict) -> DlccError:
    exc = cls.__new__(cls, *args)  # BaseException.__new__ keeps the args
    exc.__dict__.update(state)
    return exc


class ParameterError(DlccError, ValueError):
    """A parameter of a library call is out of its range (a tolerance <= 0, a time step <= 0,
    an empty name); ``field`` names it, ``value`` keeps what was found."""

    field: str | None
    value: Any

    def __init__(self, message: str, field: str | None = None, value: Any = None):
        self.field = field
        self.value = value
        super().__init__(f"[{field}] {message}" if field else message)


# --- input: files, scenarios, shapes -------------------------------------------------------


class ScenarioError(DlccError, ValueError):
    """A scenario file or dictionary is malformed; ``field`` names the offending entry."""

    field: str | None
    source: str | None
    message: str

    def __init__(self, message: str, field: str | None = None, source: str | None = None):
        self.field = field
        self.source = source
        self.message = message
        where = ""
        if source:
            where += f"{source}: "
        if field:
            where += f"[{field}] "
        super().__init__(where + message)


class ShapeError(DlccError, ValueError):
    """An array has the wrong shape: the message says expected versus found."""

    name: str
    expected: Any
    found: Any

    def __init__(self, name: str, expected: Any, found: Any):
        self.name = name
        self.expected = expected
        self.found = found
        super().__init__(f"{name}: expected shape {expected}, found {found}")


# --- robot model ------------------------------------------------------------------------------


class ModelError(DlccError, ValueError):
    """A robot description cannot be loaded or used (malformed URDF, bad mass, ...)."""


class RobotFileNotFoundError(ModelError, FileNotFoundError):
    """A URDF (or xacro) file, or a named example-robot-data robot, does not exist."""


class UnknownNameError(ModelError, KeyError):
    """A frame or joint name is not in the model; ``valid`` lists the names that are."""

    kind: str
    name: str
    valid: list[str]

    def __init__(self, kind: str, name: str, valid: Iterable[str]):
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        super().__init__(f"unknown {kind} {name!r}; valid {kind} names: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would otherwise print the repr of the message
        return self.where + str(self.args[0])


class UrdfError(ModelError):
    """A URDF is malformed or physically impossible; ``element`` names the link or joint
    (``"joint 'elbow'"``, ``"line 12"``), ``path`` the file."""

    path: str
    element: str | None
    message: str

    def __init__(self, path: str | Path, element: str | None, message: str):
        self.path = str(path)
        self.element = element
        self.message = message
        where = f"{self.path}: " + (f"{element}: " if element else "")
        super().__init__(where + message)


class MeshOutsideError(UrdfError):
    """A mesh reference leaves the folders the URDF may read (``dlcc_pin.urdf_check``)."""


class DlccWarning(UserWarning):
    """Root of the package's warnings: the CLI prints each as one ``warning: ...`` line."""


class UrdfWarning(DlccWarning):
    """Something in a URDF looks wrong but the robot still loads (printed as ``warning: ...``)."""


class QuadratureWarning(DlccWarning):
    """A GHJB design's Galerkin integrals did not converge within their node budget
    (:func:`dlcc_pin.ghjb.converge_quadrature`)."""


class StiffLoopWarning(DlccWarning):
    """The closed loop's fastest pole forces an RK4 step far below ``dt_max``: every run takes
    that many steps (``dlcc check`` says how many and why)."""


class MissingMeshWarning(UrdfWarning):
    """Visual meshes of a URDF were not found: the robot loads without them (a warning, not an
    error: nothing but the replay needs them)."""


# --- constraints and desired motion ------------------------------------------------------------


class ConstraintError(DlccError, ValueError):
    """The constraint set is inconsistent (wrong count, wrong coordinates, ...)."""


class SingularJacobianError(ConstraintError):
    """The augmented Jacobian J_a is singular or badly conditioned at time ``t`` [s]."""

    t: float | None
    q: Any
    condition: float | None

    def __init__(
        self, message: str, t: float | None = None, q: Any = None, condition: float | None = None
    ):
        self.t = t
        self.q = q
        self.condition = condition
        super().__init__(message)


class UnreachableTargetError(ConstraintError):
    """The task target cannot be reached at time ``t`` [s] (``distance`` vs ``reach`` [m])."""

    t: float | None
    distance: float | None
    reach: float | None
    q: Any

    def __init__(
        self,
        message: str,
        t: float | None = None,
        distance: float | None = None,
        reach: float | None = None,
        q: Any = None,
    ):
        self.t = t
        self.distance = distance
        self.reach = reach
        self.q = q
        super().__init__(message)


class JointLimitError(ConstraintError):
    """A desired motion leaves a joint's URDF position limits: ``joint``, ``limit`` [rad or m]
    (``side`` is "lower" or "upper"), the ``value`` reached and the time ``t`` [s]."""

    joint: str | None
    side: str | None
    limit: float | None
    value: float | None
    t: float | None

    def __init__(
        self,
        message: str,
        joint: str | None = None,
        side: str | None = None,
        limit: float | None = None,
        value: float | None = None,
        t: float | None = None,
    ):
        self.joint = joint
        self.side = side
        self.limit = limit
        self.value = value
        self.t = t
        super().__init__(message)


# --- controllers --------------------------------------------------------------------------------


class ControllerError(DlccError, RuntimeError):
    """A controller cannot be designed or evaluated."""


class NotStabilizingError(ControllerError, ValueError):
    """The initial controller does not stabilise the linearisation (``eigenvalues`` attached)."""

    eigenvalues: Any

    def __init__(self, message: str, eigenvalues: Any = None):
        self.eigenvalues = eigenvalues
        super().__init__(message)



class ProblemDefinitionError(ControllerError, ParameterError):
    """A controller design problem is ill-posed: a weight matrix that is not symmetric or not
    (semi)definite, an empty state box, a negative running cost, an origin that is no equilibrium.
    ``field`` names the input, ``value`` keeps what was found (see :class:`ParameterError`)."""


class GalerkinError(ControllerError):
    """The successive Galerkin iteration failed; ``problem`` keeps what it failed on, ``history``
    the coefficients so far (one row per iteration), ``state`` the state at which the model
    returned a non-finite value (when that was the cause)."""

    problem: Any
    iteration: int | None
    history: Any
    state: Any

    def __init__(
        self,
        message: str,
        problem: Any = None,
        iteration: int | None = None,
        history: Any = None,
        state: Any = None,
    ):
        self.problem = problem
        self.iteration = iteration
        self.history = history
        self.state = state
        super().__init__(message)


class SingularGalerkinError(GalerkinError):
    """The Galerkin matrix A is singular or numerically rank deficient; ``condition`` is its
    2-norm condition number (None when a basis function vanishes on every node)."""

    condition: float | None

    def __init__(self, message: str, *, condition: float | None = None, **context: Any):
        self.condition = condition
        super().__init__(message, **context)


class DivergenceError(GalerkinError):
    """The successive approximation diverges or oscillates instead of converging."""


# --- simulation and search ------------------------------------------------------------------------


class SimulationError(DlccError, RuntimeError):
    """A simulation produced a non-finite value at time ``t`` [s]."""

    t: float | None
    state: Any

    def __init__(self, message: str, t: float | None = None, state: Any = None):
        self.t = t
        self.state = state
        super().__init__(message)


class SizeLimitError(DlccError, ValueError):
    """A setting asks for more work than the stated limits allow (``dlcc_pin.limits``);
    ``field`` names the setting, ``count`` the estimated size, ``limit`` the limit."""

    field: str
    count: float
    limit: float

    def __init__(self, message: str, field: str, count: float, limit: float):
        self.field = field
        self.count = count
        self.limit = limit
        super().__init__(message)


class NoFeasiblePayloadError(DlccError, RuntimeError):
    """Even the smallest payload tried is infeasible: ``reason`` says which constraint fails."""

    reason: Any

    def __init__(self, message: str, reason: Any = None):
        self.reason = reason
        super().__init__(message)


class SweepError(DlccError, RuntimeError):
    """A map (``dlcc sweep``) cannot run: a bad engine setting, an unreachable Dask scheduler."""


# --- visualisation ---------------------------------------------------------------------------


class ReplayInputError(DlccError, ValueError):
    """A replay cannot be built from its input (a folder without ``result.json``, a run file that
    does not match the robot...); ``path`` names the file or folder at fault."""

    path: Path | None

    def __init__(self, message: str, path: Any = None):
        self.path = None if path is None else Path(path)
        super().__init__(message)


class ReplayServerError(DlccError, RuntimeError):
    """The live meshcat server did not start or stopped answering; ``log`` holds its output."""

    log: str

    def __init__(self, message: str, log: str = ""):
        self.log = log
        super().__init__(message)


class OutputError(DlccError, OSError):
    """An output folder cannot be used or written (``dlcc_pin.outputs``); ``path`` names it.
    The folder keeps its previous content."""

    path: Path | None

    def __init__(self, message: str, path: str | Path | None = None):
        self.path = None if path is None else Path(path)
        super().__init__(message)

    def __str__(self) -> str:  # OSError would print its errno tuple
        return self.where + str(self.args[0])


class MissingExtraError(DlccError, ImportError):
    """An optional dependency is missing; the message names the ``pip install`` that fixes it."""


__all__ = [
    "ConstraintError",
    "ControllerError",
    "DivergenceError",
    "DlccError",
    "DlccWarning",
    "GalerkinError",
    "JointLimitError",
    "MeshOutsideError",
    "MissingExtraError",
    "MissingMeshWarning",
    "ModelError",
    "NoFeasiblePayloadError",
    "NotStabilizingError",
    "OutputError",
    "ParameterError",
    "ProblemDefinitionError",
    "QuadratureWarning",
    "ReplayInputError",
    "ReplayServerError",
    "RobotFileNotFoundError",
    "ScenarioError",
    "ShapeError",
    "SimulationError",
    "SingularGalerkinError",
    "SingularJacobianError",
    "SizeLimitError",
    "StiffLoopWarning",
    "SweepError",
    "UnknownNameError",
    "UnreachableTargetError",
    "UrdfError",
    "UrdfWarning",
]
