"""dlcc_pin: dynamic load carrying capacity of mobile manipulators, on Pinocchio.

The modules follow the data (paper section in brackets):

* :mod:`~dlcc_pin.robot` — URDF on a planar / prismatic / fixed base, paper coordinates (Eq. 1-9)
* :mod:`~dlcc_pin.constraints`, :mod:`~dlcc_pin.motion` — augmented Jacobian, desired motion
  (Eq. 3-8)
* :mod:`~dlcc_pin.reduced` — reduced state-space model of the non-redundant joints (Eq. 10-15)
* :mod:`~dlcc_pin.trajectory`, :mod:`~dlcc_pin.paper_paths` — paths and time laws
* :mod:`~dlcc_pin.basis`, :mod:`~dlcc_pin.quadrature`, :mod:`~dlcc_pin.ghjb` — successive
  Galerkin approximation of the HJB equation (Eq. 16-30)
* :mod:`~dlcc_pin.controllers`, :mod:`~dlcc_pin.ghjb_controller` — tracking controllers
* :mod:`~dlcc_pin.motor`, :mod:`~dlcc_pin.simulate`, :mod:`~dlcc_pin.dlcc` — motor envelope,
  closed loop, payload search (Eq. 31-33, Figure 3)
* :mod:`~dlcc_pin.spec`, :mod:`~dlcc_pin.scenario` — one frozen spec per TOML table, the
  scenario and its study; :mod:`~dlcc_pin.registry` — name -> class for controllers, trajectory
  and constraint kinds
* :mod:`~dlcc_pin.report`, :mod:`~dlcc_pin.cli` —
  outputs, command line; :mod:`~dlcc_pin.plots` and :mod:`~dlcc_pin.replay` (matplotlib,
  Meshcat) are imported on demand.

The top-level names are imported lazily (PEP 562 ``__getattr__``): ``import dlcc_pin`` loads only
the error classes; ``dlcc_pin.find_dlcc`` imports its module on first use.

``dlcc_pin.simulate`` is the submodule (``import dlcc_pin.simulate as m`` and ``from dlcc_pin import
simulate`` both give it, as ``from dlcc_pin import motion`` gives its module); the closed-loop
function is ``dlcc_pin.simulate.simulate`` (``from dlcc_pin.simulate import simulate``).
"""

from typing import TYPE_CHECKING

from .errors import (
    ConstraintError,
    ControllerError,
    DivergenceError,
    DlccError,
    DlccWarning,
    GalerkinError,
    JointLimitError,
    MeshOutsideError,
    MissingExtraError,
    MissingMeshWarning,
    ModelError,
    NoFeasiblePayloadError,
    NotStabilizingError,
    OutputError,
    ParameterError,
    ProblemDefinitionError,
    QuadratureWarning,
    ReplayInputError,
    ReplayServerError,
    RobotFileNotFoundError,
    ScenarioError,
    ShapeError,
    SimulationError,
    SingularGalerkinError,
    SingularJacobianError,
    SizeLimitError,
    StiffLoopWarning,
    SweepError,
    UnknownNameError,
    UnreachableTargetError,
    UrdfError,
    UrdfWarning,
)

_LAZY = {  # public name -> module that defines it (imported on first use, PEP 562)
    "ComputedTorqueController": "controllers",
    "ConstantOrientation": "orientation",
    "ConstraintSet": "constraints",
    "Controller": "controllers",
    "CoordinatePath": "constraints",
    "CustomBasis": "basis",
    "DesiredMotion": "motion",
    "DlccProblem": "dlcc",
    "DlccResult": "dlcc",
    "FrameTask": "constraints",
    "GhjbController": "ghjb_controller",
    "GhjbDesignOptions": "ghjb_controller",
    "GhjbOptions": "ghjb",
    "GhjbProblem": "ghjb",
    "GhjbSolution": "ghjb",
    "JointCombination": "constraints",
    "LqrController": "controllers",
    "MonomialBasis": "basis",
    "MotorEnvelope": "motor",
    "NoSlip": "constraints",
    "OpenLoopBound": "dlcc",
    "OrientationInterpolation": "orientation",
    "QuadratureSpec": "quadrature",
    "ReducedModel": "reduced",
    "RobotModel": "robot",
    "Scenario": "scenario",
    "SimulationOptions": "simulate",
    "SimulationResult": "simulate",
    "SearchOptions": "dlcc",
    "Study": "scenario",
    "build_study": "scenario",
    "check_scenario": "scenario",
    "find_dlcc": "dlcc",
    "load_robot": "robot",
    "load_scenario": "scenario",
    "lqr_gain": "lqr",
    "monomial_basis": "basis",
    "open_loop_bound": "dlcc",
    "solve_desired_motion": "motion",
    "solve_ghjb": "ghjb",
}

if TYPE_CHECKING:  # what static analysis sees (the names above, imported eagerly)
    from . import simulate as simulate  # the submodule (module docstring)
    from .basis import CustomBasis, MonomialBasis, monomial_basis
    from .constraints import ConstraintSet, CoordinatePath, FrameTask, JointCombination, NoSlip
    from .controllers import ComputedTorqueController, Controller, LqrController
    from .dlcc import (
        DlccProblem,
        DlccResult,
        OpenLoopBound,
        SearchOptions,
        find_dlcc,
        open_loop_bound,
    )
    from .ghjb import GhjbOptions, GhjbProblem, GhjbSolution, solve_ghjb
    from .ghjb_controller import GhjbController, GhjbDesignOptions
    from .lqr import lqr_gain
    from .motion import DesiredMotion, solve_desired_motion
    from .motor import MotorEnvelope
    from .orientation import ConstantOrientation, OrientationInterpolation
    from .quadrature import QuadratureSpec
    from .reduced import ReducedModel
    from .robot import RobotModel, load_robot
    from .scenario import Scenario, Study, build_study, check_scenario, load_scenario
    from .simulate import SimulationOptions, SimulationResult


# Submodules reachable as attributes before anyone imported them. ``simulate`` is the one module
# named like a function it defines: the name is the module (never shadowed by the function), and
# ``dlcc_pin.simulate`` works right after ``import dlcc_pin`` as it did when it was the function.
_SUBMODULES = frozenset({"simulate"})


def __getattr__(name: str):
    """Import the module behind a public name on first use: ``import dlcc_pin`` stays light
    (no scipy, matplotlib or Meshcat; Pinocchio only when a model is needed)."""
    from importlib import import_module

    if name in _SUBMODULES:
        return import_module(f".{name}", __name__)  # the import sets it as the attribute
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'dlcc_pin' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY) | _SUBMODULES)


from ._version import __version__  # noqa: E402  (a module of its own: the layers)

__all__ = [
    "ComputedTorqueController",
    "ConstantOrientation",
    "ConstraintError",
    "ConstraintSet",
    "Controller",
    "ControllerError",
    "CoordinatePath",
    "CustomBasis",
    "DesiredMotion",
    "DivergenceError",
    "DlccError",
    "DlccProblem",
    "DlccResult",
    "DlccWarning",
    "FrameTask",
    "GalerkinError",
    "GhjbController",
    "GhjbDesignOptions",
    "GhjbOptions",
    "GhjbProblem",
    "GhjbSolution",
    "JointCombination",
    "JointLimitError",
    "LqrController",
    "MeshOutsideError",
    "MissingExtraError",
    "MissingMeshWarning",
    "ModelError",
    "MonomialBasis",
    "MotorEnvelope",
    "NoFeasiblePayloadError",
    "NoSlip",
    "NotStabilizingError",
    "OpenLoopBound",
    "OrientationInterpolation",
    "OutputError",
    "ParameterError",
    "ProblemDefinitionError",
    "QuadratureSpec",
    "QuadratureWarning",
    "ReducedModel",
    "ReplayInputError",
    "ReplayServerError",
    "RobotFileNotFoundError",
    "RobotModel",
    "Scenario",
    "ScenarioError",
    "SearchOptions",
    "ShapeError",
    "SimulationError",
    "SimulationOptions",
    "SimulationResult",
    "SingularGalerkinError",
    "SingularJacobianError",
    "SizeLimitError",
    "StiffLoopWarning",
    "Study",
    "SweepError",
    "UnknownNameError",
    "UnreachableTargetError",
    "UrdfError",
    "UrdfWarning",
    "__version__",
    "build_study",
    "check_scenario",
    "find_dlcc",
    "load_robot",
    "load_scenario",
    "lqr_gain",
    "monomial_basis",
    "open_loop_bound",
    "solve_desired_motion",
    "solve_ghjb",
]
