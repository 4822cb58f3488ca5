"""Robot model layer: a URDF on a planar, prismatic or fixed base, in the paper's coordinates.

Pinocchio works with its own configuration layout. A planar root joint (``JointModelPlanar``) has
``q = [x, y, cos th, sin th]`` and *local* velocities ``v = [vx, vy, wz]``; a URDF ``continuous``
joint has ``q = [cos a, sin a]``. The paper (Eq. 1, 34) uses minimal coordinates: for a planar
base ``q = [x_f, y_f, theta0, q_arm...]`` with ``qdot = dq/dt`` in the world frame. This module
keeps Pinocchio's layout inside and exposes the paper's coordinates: every dynamic quantity here
(M, bias, Jacobians) is expressed in them, through the velocity map

    v_pin = T(q) qdot,     a_pin = T(q) qddot + Tdot(q, qdot) qdot,     tau = T(q)' tau_pin,

with ``T = blockdiag(R(theta0)', I)`` for a planar base and ``T = I`` otherwise.

Mass matrices use ``pin.crba`` (symmetrised explicitly: the C++ API fills only the upper triangle),
bias forces ``pin.rnea`` with zero acceleration, frame Jacobians ``pin.computeFrameJacobian`` in
``LOCAL_WORLD_ALIGNED``.
"""

from __future__ import annotations

import functools
import importlib.metadata
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import (
    MissingExtraError,
    ModelError,
    RobotFileNotFoundError,
    ShapeError,
    UnknownNameError,
    UrdfError,
)
from .paths import inspect_path
from .text import quote, terminal_line
from .urdf_check import UrdfCheck, check_bodies, check_urdf

BASE_TYPES = ("planar", "prismatic", "fixed")
#: named directions of a prismatic base (``axis = "x"``)
AXIS_VECTORS = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def _jacobian6(model: pin.Model, data: pin.Data, q_pin: np.ndarray, fid: int, ref) -> np.ndarray:
    """``pin.computeFrameJacobian`` as a (6, nv) array: the binding returns a (6,) vector for a
    model with one velocity coordinate."""
    return np.reshape(pin.computeFrameJacobian(model, data, q_pin, fid, ref), (6, -1))


def symmetric_crba(model: pin.Model, data: pin.Data, q_pin: np.ndarray) -> np.ndarray:
    """Joint-space inertia M(q) in Pinocchio's coordinates, both triangles filled (paper Eq. 9).

    ``pin.crba`` fills only the upper triangle; the lower one is copied from it here. The
    returned array is a fresh copy (``data.M`` keeps its own triangle).
    """
    M = pin.crba(model, data, q_pin)
    lower = _LOWER.get(model.nv)
    if lower is None:
        lower = _LOWER.setdefault(model.nv, np.tril_indices(model.nv, -1))
    M[lower] = M.T[lower]
    return M


_LOWER: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # strict lower-triangle indices by size


# --- locating robot files -----------------------------------------------------------------------


@functools.cache  # the installed distribution's files do not change while we run
def example_robot_data_share() -> Path:
    """Folder that holds ``example-robot-data/`` (the ``package://`` root of its URDFs).

    Found through the installed distribution's file list (``importlib.metadata``, about 30 ms:
    looked up once per process), never a hard-coded path.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:  # pragma: no cover - a dependency
        raise MissingExtraError(
            "example-robot-data is not installed: pip install example-robot-data"
        ) from exc
    for f in dist.files or ():
        parts = Path(str(f)).parts
        if "example-robot-data" in parts:
            i = parts.index("example-robot-data")
            if i > 0 and parts[i - 1] == "share":
                return Path(str(dist.locate_file(Path(*parts[:i])))).resolve()
    raise ModelError("example-robot-data is installed but ships no share/example-robot-data folder")


def example_robot_names() -> dict[str, Path]:
    """Map robot names to URDF paths in example-robot-data (``ur5`` -> ``ur5_robot.urdf``)."""
    return dict(_example_robot_names())


@functools.cache  # a glob over the shipped robots, once per process
def _example_robot_names() -> dict[str, Path]:
    share = example_robot_data_share()
    names: dict[str, Path] = {}
    for path in sorted((share / "example-robot-data" / "robots").glob("*/*/*.urdf")):
        stem = path.stem
        names.setdefault(stem, path)
        if stem.endswith("_robot"):
            names.setdefault(stem[: -len("_robot")], path)
    return names


def resolve_robot_source(source: str | Path) -> tuple[Path, list[str]]:
    """Return the URDF (or xacro) path and the package directories for ``source``.

    ``source`` is a file path, or ``"erd:NAME"`` / a bare name of an example-robot-data robot
    (e.g. ``"ur5"``, ``"panda"``) when no such file exists.
    """
    text = str(source)
    erd_name = text[4:] if text.startswith("erd:") else None
    why = "not found"
    if erd_name is None:
        if not text.strip():
            raise RobotFileNotFoundError(
                f"robot source {text!r} is empty: give a URDF or xacro file, or the name of an "
                "example-robot-data robot"
            )
        path = Path(text).expanduser()
        kind, why = inspect_path(path)
        shown = quote(text, 200)
        if kind == "file":
            return path.resolve(), [str(path.resolve().parent)]
        if kind == "folder":
            raise RobotFileNotFoundError(f"robot source {shown} is a folder, not a URDF file")
        if kind == "other":
            raise RobotFileNotFoundError(f"robot source {shown} {why}: give a URDF or xacro file")
        if kind == "unusable":
            raise RobotFileNotFoundError(f"robot source {shown} {why}")
    looks_like_name = erd_name is not None or ("/" not in text and "." not in text)
    if looks_like_name:
        name = erd_name if erd_name is not None else text
        names = example_robot_names()
        if name in names:
            return names[name], [str(example_robot_data_share())]
        raise RobotFileNotFoundError(
            f"no example-robot-data robot named {name!r}; available: {', '.join(sorted(names))}"
        )
    if why != "not found":  # a dangling symlink, a path through a file
        raise RobotFileNotFoundError(f"robot file {quote(text, 200)} {why}")
    raise RobotFileNotFoundError(f"robot file not found: {text}")


def _expand_xacro(path: Path) -> str:
    """Expand a ``.xacro`` file to URDF text with the ``xacrodoc`` package (offline, in memory:
    no file is left in the system temp folder)."""
    try:
        from xacrodoc import XacroDoc
    except ImportError as exc:
        raise MissingExtraError(
            f"{path.name} is a xacro file; expanding it needs xacrodoc: pip install xacrodoc"
        ) from exc
    try:
        return XacroDoc.from_file(str(path)).to_urdf_string()
    except Exception as exc:  # xacrodoc raises various exception types
        raise ModelError(f"cannot expand xacro file {path}: {terminal_line(str(exc))}") from exc


def _check_mass_matrix(model: pin.Model, path: Path) -> None:
    """Refuse a model whose joint-space inertia is singular at the neutral configuration (a
    joint that moves no mass or no inertia about its axis), naming the joint."""
    if model.nv == 0:
        return
    data = model.createData()
    M = pin.crba(model, data, pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T
    scale = max(float(np.max(np.abs(np.diag(M)))), 1e-300)
    eig, vec = np.linalg.eigh(M)
    if eig[0] > 1e-12 * scale and np.all(np.isfinite(M)):
        return
    worst = int(np.argmax(np.abs(vec[:, 0])))
    name = next(
        model.names[j]
        for j in range(1, model.njoints)
        if model.joints[j].idx_v <= worst < model.joints[j].idx_v + model.joints[j].nv
    )
    raise UrdfError(
        path,
        f"joint {quote(name)}",
        f"the mass matrix is singular at the neutral configuration (smallest eigenvalue "
        f"{eig[0]:.3g}, largest {eig[-1]:.3g}): this joint moves no mass or no inertia about "
        "its axis",
    )


# --- the model ------------------------------------------------------------------------------------


def find_frame(model: pin.Model, name: str) -> int:
    """The id of the frame called ``name`` in ``model``.

    A URDF's links and joints share Pinocchio's one list of frames, so a joint and a link may
    carry the same name (the Unitree Z1's ``gripperStator``, where Pinocchio's ``getFrameId``
    raises "Several frames match the filter"): the link's (``BODY``) frame is taken then. Raises
    :class:`UnknownNameError` (the valid names listed) when no frame has the name, and
    :class:`ModelError` naming every match when several remain (two frames of the same type).
    """
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    if len(ids) == 1:
        return ids[0]
    if not ids:
        raise UnknownNameError("frame", name, sorted({f.name for f in model.frames}))
    bodies = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    if len(bodies) == 1:
        return bodies[0]
    found = ", ".join(
        f"frame {i} ({str(model.frames[i].type).rsplit('.', 1)[-1]}, on joint "
        f"{model.names[model.frames[i].parentJoint]!r})"
        for i in ids
    )
    raise ModelError(
        f"{len(ids)} frames are named {name!r}: {found}; no single link (BODY) frame among them "
        "to take, rename one of them in the URDF"
    )


@dataclass(frozen=True)
class BaseSpec:
    """The floating base added below the URDF's root link.

    ``kind`` is ``"planar"`` (x, y, heading in the horizontal plane), ``"prismatic"`` (a linear
    track along ``axis``) or ``"fixed"`` (no base joint: the URDF may still contain its own).
    """

    kind: str = "planar"
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.kind not in BASE_TYPES:
            raise ModelError(f"unknown base type {self.kind!r}; valid: {', '.join(BASE_TYPES)}")
        norm = float(np.linalg.norm(self.axis))
        if self.kind == "prismatic" and not norm > 0.0:
            raise ModelError(f"prismatic base axis must be non-zero, got {self.axis}")

    def root_joint(self) -> pin.JointModel | None:
        if self.kind == "planar":
            return pin.JointModelPlanar()
        if self.kind == "prismatic":
            axis = np.asarray(self.axis, dtype=float)
            return pin.JointModelPrismaticUnaligned(axis / np.linalg.norm(axis))
        return None


class RobotModel:
    """A Pinocchio model seen in the paper's minimal coordinates.

    Attributes:
        model: the Pinocchio model (its inertias include the payload, if any).
        visual_model: visual geometry (``None`` when loaded without visuals), built on first
            use when given as a function (:func:`load_robot` does: Pinocchio reading the meshes
            takes 0.4-0.9 s for example-robot-data's arms, and only a replay draws them).
        visual_meshes: the mesh files of the visual geometry, known without building it.
        ee_frame: name of the end-effector frame (tool point of the payload).
        base: the floating base specification.
        payload_mass: point payload attached at ``ee_frame`` [kg].
        coordinate_names: one name per paper coordinate (length ``n``).

    Methods take paper coordinates ``q`` (n,), ``qdot`` (n,), ``qddot`` (n,). A private
    ``pin.Data`` is reused between calls; returned arrays are fresh copies.
    """

    def __init__(
        self,
        model: pin.Model,
        ee_frame: str,
        base: BaseSpec,
        *,
        visual_model: pin.GeometryModel | Callable[[], pin.GeometryModel] | None = None,
        source: Path | None = None,
        payload_mass: float = 0.0,
        empty_model: pin.Model | None = None,
        full_model: pin.Model | None = None,
        locked: dict[str, float] | None = None,
        missing_visuals: Sequence[tuple[str, str]] = (),
        visual_meshes: Sequence[str] | None = None,
    ):
        self.model = model
        #: visual meshes not found when loading, ``(link, reference)`` pairs (left out of
        #: ``visual_model``; the replay draws stand-ins)
        self.missing_visuals: tuple[tuple[str, str], ...] = tuple(missing_visuals)
        #: the model before Pinocchio's reduction (locked joints still in it), without payload
        self.full_model = full_model
        #: joints locked by the reduction, name -> value [rad or m]
        self.locked: dict[str, float] = dict(locked or {})
        self._visuals = _LazyGeometry(visual_model)
        if visual_meshes is None:  # from the geometry given (a function: none known)
            built = visual_model if isinstance(visual_model, pin.GeometryModel) else None
            visual_meshes = [] if built is None else [g.meshPath for g in built.geometryObjects]
        self.visual_meshes: tuple[str, ...] = tuple(visual_meshes)
        self.base = base
        self.source = source
        self.payload_mass = float(payload_mass)
        self._empty_model = empty_model if empty_model is not None else model
        self._local = threading.local()  # one pin.Data per thread (the data property)
        self.ee_frame = ee_frame
        self.ee_frame_id = find_frame(model, ee_frame)
        self._layout()

    @property
    def data(self) -> pin.Data:
        """Pinocchio's workspace for :attr:`model`, one per thread (``model.createData()`` on
        a thread's first use): the model is shared and read-only, the data is not, so two
        threads may simulate the same robot side by side (as Pinocchio separates them)."""
        local = self._local
        data = getattr(local, "data", None)
        if data is None:
            data = local.data = self.model.createData()
        return data

    @property
    def visual_model(self) -> pin.GeometryModel | None:
        """The visual geometry (None without visuals), built on first use (shared with the
        robot's :meth:`with_payload` copies). Raises :class:`~dlcc_pin.errors.ModelError` if
        Pinocchio cannot read a mesh."""
        return self._visuals.get()

    @visual_model.setter
    def visual_model(self, value: pin.GeometryModel | None) -> None:
        self._visuals = _LazyGeometry(value)

    # -- layout of the paper coordinates ----------------------------------------------

    def _layout(self) -> None:
        model = self.model
        names: list[str] = []
        # per joint: (kind, idx_q, idx_v, nv); kind in {"planar", "same", "angle"}
        segments: list[tuple[str, int, int, int]] = []
        for j in range(1, model.njoints):
            jm = model.joints[j]
            jname = model.names[j]
            short = jm.shortname()
            if short == "JointModelPlanar":
                segments.append(("planar", jm.idx_q, jm.idx_v, 3))
                root = j == 1 and jname == "root_joint"
                names += ["x_f", "y_f", "theta0"] if root else [f"{jname}_{s}" for s in "xyt"]
            elif jm.nq == jm.nv:
                segments.append(("same", jm.idx_q, jm.idx_v, jm.nv))
                if j == 1 and jname == "root_joint" and self.base.kind == "prismatic":
                    names.append("x_f")
                else:
                    names += [jname] if jm.nv == 1 else [f"{jname}_{k}" for k in range(jm.nv)]
            elif jm.nq == 2 and jm.nv == 1:  # continuous joint: q = [cos, sin]
                segments.append(("angle", jm.idx_q, jm.idx_v, 1))
                names.append(jname)
            else:
                raise ModelError(
                    f"joint {jname!r} of type {short} has no minimal-coordinate chart here; "
                    "supported: revolute, prismatic, continuous joints and a planar base"
                )
        self._segments = segments
        self.coordinate_names: tuple[str, ...] = tuple(names)
        self._planar = [s for s in segments if s[0] == "planar"]
        self._angles = [s for s in segments if s[0] == "angle"]
        self._identity_q = not self._planar and not self._angles
        self._root_planar = (
            len(self._planar) == 1 and segments[0][0] == "planar" and not self._angles
        )
        self._zero_v = np.zeros(model.nv)
        self._eye = np.eye(model.nv)

    @property
    def n(self) -> int:
        """Number of paper coordinates n_s (= Pinocchio's nv)."""
        return self.model.nv

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the Pinocchio joints, universe excluded."""
        return tuple(self.model.names[1:])

    def index(self, name: str) -> int:
        """Index of a paper coordinate by name (``"x_f"``, ``"theta0"``, a joint name)."""
        if name in self.coordinate_names:
            return self.coordinate_names.index(name)
        raise UnknownNameError("coordinate", name, self.coordinate_names)

    def frame_id(self, frame: str | None = None) -> int:
        """Pinocchio frame id; ``None`` means the end-effector frame."""
        if frame is None:
            return self.ee_frame_id
        return find_frame(self.model, frame)

    # -- coordinate conversion ------------------------------------------------------------

    def to_pinocchio(self, q: np.ndarray, qdot: np.ndarray | None = None):
        """Paper coordinates -> Pinocchio ``(q_pin, v_pin)`` (``v_pin`` is None without qdot)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise ShapeError("q", (self.n,), q.shape)
        if self._identity_q:
            q_pin = q.copy()
        elif self._root_planar:  # the planar root first, one coordinate per other joint
            q_pin = np.empty(self.model.nq)
            th = q[2]
            q_pin[0], q_pin[1], q_pin[2], q_pin[3] = q[0], q[1], math.cos(th), math.sin(th)
            q_pin[4:] = q[3:]
        else:
            q_pin = np.empty(self.model.nq)
            for kind, iq, iv, nv in self._segments:
                if kind == "planar":
                    th = q[iv + 2]
                    q_pin[iq : iq + 4] = (q[iv], q[iv + 1], math.cos(th), math.sin(th))
                elif kind == "angle":
                    q_pin[iq : iq + 2] = (math.cos(q[iv]), math.sin(q[iv]))
                else:
                    q_pin[iq : iq + nv] = q[iv : iv + nv]
        if qdot is None:
            return q_pin, None
        return q_pin, self.velocity_to_pinocchio(q, qdot)

    def velocity_to_pinocchio(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """``v_pin = T(q) qdot``: world-frame base rates -> the planar joint's local rates."""
        v = np.array(qdot, dtype=float)
        if v.shape != (self.n,):
            raise ShapeError("qdot", (self.n,), v.shape)
        for _, _, iv, _ in self._planar:
            c, s = math.cos(q[iv + 2]), math.sin(q[iv + 2])
            vx, vy = v[iv], v[iv + 1]
            v[iv], v[iv + 1] = c * vx + s * vy, -s * vx + c * vy
        return v

    def velocity_from_pinocchio(self, q: np.ndarray, v_pin: np.ndarray) -> np.ndarray:
        """``qdot = T(q)' v_pin`` (T is orthogonal)."""
        qdot = np.array(v_pin, dtype=float)
        for _, _, iv, _ in self._planar:
            c, s = math.cos(q[iv + 2]), math.sin(q[iv + 2])
            vx, vy = qdot[iv], qdot[iv + 1]
            qdot[iv], qdot[iv + 1] = c * vx - s * vy, s * vx + c * vy
        return qdot

    def from_pinocchio(self, q_pin: np.ndarray, v_pin: np.ndarray | None = None):
        """Pinocchio ``(q_pin, v_pin)`` -> paper ``(q, qdot)``; headings by ``atan2(sin, cos)``."""
        q_pin = np.asarray(q_pin, dtype=float)
        if q_pin.shape != (self.model.nq,):
            raise ShapeError("q_pin", (self.model.nq,), q_pin.shape)
        q = np.empty(self.n)
        for kind, iq, iv, nv in self._segments:
            if kind == "planar":
                q[iv : iv + 3] = (
                    q_pin[iq],
                    q_pin[iq + 1],
                    math.atan2(q_pin[iq + 3], q_pin[iq + 2]),
                )
            elif kind == "angle":
                q[iv] = math.atan2(q_pin[iq + 1], q_pin[iq])
            else:
                q[iv : iv + nv] = q_pin[iq : iq + nv]
        if v_pin is None:
            return q, None
        return q, self.velocity_from_pinocchio(q, v_pin)

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        """The matrix T(q) with ``v_pin = T(q) qdot``, shape (n, n)."""
        T = self._eye.copy()
        for _, _, iv, _ in self._planar:
            c, s = math.cos(q[iv + 2]), math.sin(q[iv + 2])
            T[iv, iv], T[iv, iv + 1], T[iv + 1, iv], T[iv + 1, iv + 1] = c, s, -s, c
        return T

    def _acc_bias(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """``Tdot(q, qdot) qdot``: the acceleration the planar chart adds, shape (n,)."""
        out = np.zeros(self.n)
        for _, _, iv, _ in self._planar:
            th, w = q[iv + 2], qdot[iv + 2]
            c, s = math.cos(th), math.sin(th)
            vx, vy = qdot[iv], qdot[iv + 1]
            # d/dt (R' v_world) = R' a_world + w * (-s vx + c vy, -c vx - s vy)
            out[iv] = w * (-s * vx + c * vy)
            out[iv + 1] = w * (-c * vx - s * vy)
        return out

    def acceleration_to_pinocchio(self, q, qdot, qddot) -> np.ndarray:
        """``a_pin = T qddot + Tdot qdot``."""
        return self.velocity_to_pinocchio(q, qddot) + self._acc_bias(q, qdot)

    def to_pinocchio_batch(
        self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray | None = None
    ):
        """Rows of paper ``(q, qdot, qddot)``, shape (N, n) each -> Pinocchio
        ``(q_pin (N, nq), v_pin (N, nv), a_pin (N, nv))`` with ``v_pin = T qdot`` and
        ``a_pin = T qddot + Tdot qdot`` (the row-by-row methods above, vectorised; q_pin is
        :meth:`to_pinocchio_rows`). Without ``qddot``, ``a_pin = Tdot qdot`` (as
        :meth:`_acc_bias`: no zero rotated in)."""
        q, qdot = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qdot))
        q_pin = self.to_pinocchio_rows(q)
        v_pin = qdot.copy()
        if qddot is None:
            a_pin = np.zeros(qdot.shape)
        else:
            qddot = np.atleast_2d(np.asarray(qddot, dtype=float))
            a_pin = qddot.copy()
        for _, iq, iv, _ in self._planar:
            c, s = q_pin[:, iq + 2], q_pin[:, iq + 3]  # cos, sin of the heading
            w, vx, vy = qdot[:, iv + 2], qdot[:, iv], qdot[:, iv + 1]
            v_pin[:, iv], v_pin[:, iv + 1] = c * vx + s * vy, -s * vx + c * vy
            if qddot is None:
                a_pin[:, iv] = w * (-s * vx + c * vy)
                a_pin[:, iv + 1] = w * (-c * vx - s * vy)
            else:
                ax, ay = qddot[:, iv], qddot[:, iv + 1]
                a_pin[:, iv] = (c * ax + s * ay) + w * (-s * vx + c * vy)
                a_pin[:, iv + 1] = (-s * ax + c * ay) + w * (-c * vx - s * vy)
        return q_pin, v_pin, a_pin

    def inverse_dynamics_batch(
        self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray
    ) -> np.ndarray:
        """:meth:`rnea` at every row of ``(q, qdot, qddot)`` (N, n) [N, N m], shape (N, n): one
        vectorised coordinate conversion and one ``pin.rnea`` per row (same numbers)."""
        q_pin, v_pin, a_pin = self.to_pinocchio_batch(q, qdot, qddot)
        model, data = self.model, self.data
        rows = zip(q_pin, v_pin, a_pin, strict=True)
        tau = np.array([pin.rnea(model, data, *row) for row in rows])
        tau = tau.reshape(len(q_pin), self.n)
        q = np.atleast_2d(q)
        for _, _, iv, _ in self._planar:  # tau = T' tau_pin
            c, s = np.cos(q[:, iv + 2]), np.sin(q[:, iv + 2])
            tx, ty = tau[:, iv].copy(), tau[:, iv + 1].copy()
            tau[:, iv], tau[:, iv + 1] = c * tx - s * ty, s * tx + c * ty
        return tau

    def pinocchio_slots(self, index: int) -> tuple[str, int]:
        """Where paper coordinate ``index`` sits in Pinocchio's ``q``: ``("same", iq)`` (the
        value itself), ``("angle", iq)`` (cos at iq, sin at iq + 1, a continuous joint) or
        ``("planar", iq)`` (part of a planar joint, whose chart mixes coordinates)."""
        for kind, iq, iv, nv in self._segments:
            if iv <= index < iv + nv:
                return kind, (iq + index - iv if kind == "same" else iq)
        raise ModelError(f"coordinate index {index} out of range 0..{self.n - 1}")

    # -- dynamics (paper Eq. 9) --------------------------------------------------------------------

    def _torque_from_pinocchio(self, q: np.ndarray, tau_pin: np.ndarray) -> np.ndarray:
        return self.velocity_from_pinocchio(q, tau_pin)  # T' tau_pin, T orthogonal

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q) in paper coordinates [kg, kg m, kg m^2], shape (n, n)."""
        q_pin, _ = self.to_pinocchio(q)
        M = symmetric_crba(self.model, self.data, q_pin)
        if self._planar:
            T = self.velocity_map(q)
            M = T.T @ M @ T
        return M

    def rnea(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        """Inverse dynamics U = M qddot + C + G (paper Eq. 9) [N, N m], shape (n,)."""
        q_pin, v_pin = self.to_pinocchio(q, qdot)
        a_pin = self.acceleration_to_pinocchio(q, qdot, qddot)
        tau = pin.rnea(self.model, self.data, q_pin, v_pin, a_pin)
        return self._torque_from_pinocchio(q, tau)

    def bias(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """C(q, qdot) + G(q) in paper coordinates [N, N m], shape (n,)."""
        return self.rnea(q, qdot, np.zeros(self.n))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) in paper coordinates [N, N m], shape (n,)."""
        q_pin, _ = self.to_pinocchio(q)
        tau = pin.computeGeneralizedGravity(self.model, self.data, q_pin)
        return self._torque_from_pinocchio(q, tau)

    def mass_matrix_and_bias(self, q: np.ndarray, qdot: np.ndarray):
        """``(M, C + G)`` in one call: one coordinate conversion, one CRBA, one RNEA.

        This is the hot path of simulations; it skips the shape checks of the other methods
        (q and qdot must be float arrays of shape (n,)).
        """
        model, data = self.model, self.data
        if self._identity_q:
            M = symmetric_crba(model, data, q)
            b = pin.rnea(model, data, q, qdot, self._zero_v)
            return M, b
        if self._root_planar:  # planar root, one coordinate per other joint: inline T(q)
            th = q[2]
            c, s = math.cos(th), math.sin(th)
            q_pin = np.empty(model.nq)
            q_pin[0], q_pin[1], q_pin[2], q_pin[3] = q[0], q[1], c, s
            q_pin[4:] = q[3:]
            v_pin = qdot.copy()
            vx, vy, w = qdot[0], qdot[1], qdot[2]
            v_pin[0], v_pin[1] = c * vx + s * vy, -s * vx + c * vy
            a_pin = np.zeros(model.nv)
            a_pin[0], a_pin[1] = w * (-s * vx + c * vy), w * (-c * vx - s * vy)
            M = symmetric_crba(model, data, q_pin)
            b = pin.rnea(model, data, q_pin, v_pin, a_pin)
            Rot = np.array(((c, -s), (s, c)))  # T' = blockdiag(R, I), T = blockdiag(R', I)
            M[:2] = Rot @ M[:2]
            M[:, :2] = M[:, :2] @ Rot.T
            b[:2] = Rot @ b[:2]
            return M, b
        q_pin, v_pin = self.to_pinocchio(q, qdot)
        M = symmetric_crba(model, data, q_pin)
        b = pin.rnea(model, data, q_pin, v_pin, self._acc_bias(q, qdot))
        if self._planar:
            T = self.velocity_map(q)
            M = T.T @ M @ T
            b = T.T @ b
        return M, b

    # -- kinematics ------------------------------------------------------------

    def frame_position(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """World position of a frame (default: the end-effector) [m], shape (3,)."""
        fid = self.frame_id(frame)
        q_pin, _ = self.to_pinocchio(q)
        pin.framesForwardKinematics(self.model, self.data, q_pin)
        return self.data.oMf[fid].translation.copy()

    def frame_placement(self, q: np.ndarray, frame: str | None = None) -> pin.SE3:
        """World placement of a frame (a copy)."""
        fid = self.frame_id(frame)
        q_pin, _ = self.to_pinocchio(q)
        pin.framesForwardKinematics(self.model, self.data, q_pin)
        return pin.SE3(self.data.oMf[fid])

    def frame_jacobian(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """Linear Jacobian d p_frame / d q of a frame in the world [m / unit], shape (3, n)."""
        fid = self.frame_id(frame)
        q_pin, _ = self.to_pinocchio(q)
        J = _jacobian6(
            self.model, self.data, q_pin, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )[:3]
        if self._planar:
            J = J @ self.velocity_map(q)
        return J

    def frame_acceleration_bias(
        self, q: np.ndarray, qdot: np.ndarray, frame: str | None = None
    ) -> np.ndarray:
        """``Jdot(q, qdot) qdot``: the frame's world acceleration at zero qddot [m/s^2], (3,)."""
        fid = self.frame_id(frame)
        q_pin, v_pin = self.to_pinocchio(q, qdot)
        a_pin = self._acc_bias(q, qdot)
        pin.forwardKinematics(self.model, self.data, q_pin, v_pin, a_pin)
        acc = pin.getFrameClassicalAcceleration(
            self.model, self.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return acc.linear.copy()

    def frame_jacobian6(self, q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """Spatial Jacobian of a frame in ``LOCAL_WORLD_ALIGNED``, shape (6, n).

        Rows 0-2: velocity of the frame's origin in the world [m/s per unit of qdot]; rows 3-5:
        the frame's angular velocity in the world [rad/s per unit] (the ``WORLD`` angular rows).
        """
        fid = self.frame_id(frame)
        q_pin, _ = self.to_pinocchio(q)
        J = _jacobian6(
            self.model, self.data, q_pin, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        if self._planar:
            J = J @ self.velocity_map(q)
        return J

    def frame_acceleration_bias6(
        self, q: np.ndarray, qdot: np.ndarray, frame: str | None = None
    ) -> np.ndarray:
        """``Jdot6(q, qdot) qdot`` for :meth:`frame_jacobian6`, shape (6,): the classical
        acceleration of the frame's origin [m/s^2] and its angular acceleration [rad/s^2] in
        the world, at zero qddot."""
        fid = self.frame_id(frame)
        q_pin, v_pin = self.to_pinocchio(q, qdot)
        pin.forwardKinematics(self.model, self.data, q_pin, v_pin, self._acc_bias(q, qdot))
        acc = pin.getFrameClassicalAcceleration(
            self.model, self.data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return acc.vector.copy()

    # -- the same kinematics at many configurations (the desired motion's samples) ----------------
    # Each gives, row by row, the numbers of the single-configuration method named (bit for
    # bit): the same Pinocchio call per row, the chart's cos/sin and rotations as numpy
    # element-wise operations in the same order, the same matrix products stacked.

    def _rows(self, Q: np.ndarray, name: str = "q") -> np.ndarray:
        Q = np.asarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != self.n:
            raise ShapeError(name, ("N", self.n), Q.shape)
        return Q

    def to_pinocchio_rows(self, Q: np.ndarray) -> np.ndarray:
        """:meth:`to_pinocchio` of every row of ``Q`` (N, n): Pinocchio configurations (N, nq)."""
        Q = self._rows(Q)
        if self._identity_q:
            return Q.copy()
        q_pin = np.empty((len(Q), self.model.nq))
        for kind, iq, iv, nv in self._segments:
            if kind == "planar":
                th = Q[:, iv + 2]
                q_pin[:, iq], q_pin[:, iq + 1] = Q[:, iv], Q[:, iv + 1]
                q_pin[:, iq + 2], q_pin[:, iq + 3] = np.cos(th), np.sin(th)
            elif kind == "angle":
                q_pin[:, iq], q_pin[:, iq + 1] = np.cos(Q[:, iv]), np.sin(Q[:, iv])
            else:
                q_pin[:, iq : iq + nv] = Q[:, iv : iv + nv]
        return q_pin

    def mass_matrices_and_biases(
        self, Q: np.ndarray, Qdot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`mass_matrix_and_bias` at every row of ``(Q, Qdot)`` (N, n) each: M (N, n, n)
        and C + G (N, n) [N, N m] (paper Eq. 9), bit for bit.

        A planar root's chart (:meth:`to_pinocchio_batch`: numpy's cos/sin, equal to
        math.cos/sin bit for bit as :meth:`to_pinocchio_rows` relies on, the rates rotated
        element-wise) and the rotations of M and the bias (the same 2x2 products, stacked) are
        done for all rows at once, so that only ``pin.crba`` and ``pin.rnea`` are left in the
        loop over rows; other layouts call :meth:`mass_matrix_and_bias` row by row.
        """
        Q = self._rows(Q)
        Qdot = self._rows(Qdot, "qdot")
        N, n = Q.shape
        M = np.empty((N, n, n))
        b = np.empty((N, n))
        if not (self._identity_q or self._root_planar):
            for k in range(N):
                M[k], b[k] = self.mass_matrix_and_bias(Q[k], Qdot[k])
            return M, b
        model, data = self.model, self.data
        crba, rnea = pin.crba, pin.rnea
        if self._identity_q:
            zero = self._zero_v
            for k, (qp, vp) in enumerate(zip(Q, Qdot, strict=True)):
                M[k] = crba(model, data, qp)
                b[k] = rnea(model, data, qp, vp, zero)
        else:  # planar root, one coordinate per other joint (as mass_matrix_and_bias)
            q_pin, v_pin, a_pin = self.to_pinocchio_batch(Q, Qdot)
            c, s = q_pin[:, 2], q_pin[:, 3]  # the heading's cos and sin
            for k, (qp, vp, ap) in enumerate(zip(q_pin, v_pin, a_pin, strict=True)):
                M[k] = crba(model, data, qp)
                b[k] = rnea(model, data, qp, vp, ap)
        lower = _LOWER.get(n)
        if lower is None:
            lower = _LOWER.setdefault(n, np.tril_indices(n, -1))
        M[:, lower[0], lower[1]] = M[:, lower[1], lower[0]]  # symmetric_crba's triangle
        if self._root_planar:
            Rot = np.empty((N, 2, 2))  # T' = blockdiag(R, I), T = blockdiag(R', I)
            Rot[:, 0, 0], Rot[:, 0, 1], Rot[:, 1, 0], Rot[:, 1, 1] = c, -s, s, c
            M[:, :2] = Rot @ M[:, :2]
            M[:, :, :2] = M[:, :, :2] @ np.swapaxes(Rot, 1, 2)
            b[:, :2] = (Rot @ b[:, :2, None])[:, :, 0]
        return M, b

    def velocity_maps(self, Q: np.ndarray) -> np.ndarray:
        """:meth:`velocity_map` of every row of ``Q`` (N, n): shape (N, n, n)."""
        Q = self._rows(Q)
        T = np.zeros((len(Q), self.n, self.n))
        T[:, np.arange(self.n), np.arange(self.n)] = 1.0
        for _, _, iv, _ in self._planar:
            c, s = np.cos(Q[:, iv + 2]), np.sin(Q[:, iv + 2])
            T[:, iv, iv], T[:, iv, iv + 1], T[:, iv + 1, iv], T[:, iv + 1, iv + 1] = c, s, -s, c
        return T

    def frame_positions_and_jacobians(
        self, Q: np.ndarray, frame: str | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`frame_position` [m] (N, 3) and :meth:`frame_jacobian` (N, 3, n) of a frame at
        every row of ``Q`` (N, n), from one ``pin.computeFrameJacobian`` per row (it also
        places the frame)."""
        P, _, J = self._frame_rows(Q, frame, spatial=False)
        return P, J

    def frame_poses_and_jacobians6(
        self, Q: np.ndarray, frame: str | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The translations [m] (N, 3) and rotations (N, 3, 3) of :meth:`frame_placement` and
        :meth:`frame_jacobian6` (N, 6, n) of a frame at every row of ``Q`` (N, n)."""
        return self._frame_rows(Q, frame, spatial=True)

    def _frame_rows(self, Q, frame, spatial: bool):
        fid = self.frame_id(frame)
        q_pin = self.to_pinocchio_rows(Q)
        model, data, lwa = self.model, self.data, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        N, rows = len(q_pin), 6 if spatial else 3
        P = np.empty((N, 3))
        R = np.empty((N, 3, 3)) if spatial else None
        J = np.empty((N, rows, self.n))
        placement = data.oMf
        for k, qp in enumerate(q_pin):
            J[k] = _jacobian6(model, data, qp, fid, lwa)[:rows]
            M = placement[fid]
            P[k] = M.translation
            if spatial:
                R[k] = M.rotation
        if self._planar:
            J = J @ self.velocity_maps(Q)
        return P, R, J

    def frame_positions(self, Q: np.ndarray, frame: str | None = None) -> np.ndarray:
        """:meth:`frame_position` [m] at every row of ``Q`` (N, n): shape (N, 3)."""
        fid = self.frame_id(frame)
        model, data = self.model, self.data
        P = np.empty((len(Q), 3))
        for k, qp in enumerate(self.to_pinocchio_rows(Q)):
            pin.framesForwardKinematics(model, data, qp)
            P[k] = data.oMf[fid].translation
        return P

    def frame_acceleration_biases(
        self, Q: np.ndarray, Qdot: np.ndarray, frame: str | None = None, *, spatial: bool = False
    ) -> np.ndarray:
        """:meth:`frame_acceleration_bias` [m/s^2] at every row of ``(Q, Qdot)`` (N, n) each:
        shape (N, 3); ``spatial``: :meth:`frame_acceleration_bias6`, shape (N, 6)."""
        fid = self.frame_id(frame)
        q_pin, v_pin, a_pin = self.to_pinocchio_batch(self._rows(Q), self._rows(Qdot, "qdot"))
        model, data, lwa = self.model, self.data, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        out = np.empty((len(q_pin), 6 if spatial else 3))
        for k in range(len(q_pin)):
            pin.forwardKinematics(model, data, q_pin[k], v_pin[k], a_pin[k])
            acc = pin.getFrameClassicalAcceleration(model, data, fid, lwa)
            out[k] = acc.vector if spatial else acc.linear
        return out

    # -- limits ------------------------------------------------------------

    def effort_limits(self) -> np.ndarray:
        """URDF effort limits per paper coordinate [N, N m] (inf for a base joint)."""
        return self._per_coordinate(self.model.effortLimit)

    def velocity_limits(self) -> np.ndarray:
        """URDF velocity limits per paper coordinate [m/s, rad/s] (inf for a base joint)."""
        return self._per_coordinate(self.model.velocityLimit)

    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """URDF position limits per paper coordinate [rad or m]: ``(lower, upper)``, each
        (n,); -inf/+inf for the base, continuous joints and joints without limits."""
        lo, hi = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        for kind, iq, iv, nv in self._segments:
            if kind == "same":
                lo[iv : iv + nv] = self.model.lowerPositionLimit[iq : iq + nv]
                hi[iv : iv + nv] = self.model.upperPositionLimit[iq : iq + nv]
        lo[lo <= -1e300] = -np.inf
        hi[hi >= 1e300] = np.inf
        unset = (lo == 0.0) & (hi == 0.0)  # a URDF joint without a <limit> lower/upper
        lo[unset], hi[unset] = -np.inf, np.inf
        return lo, hi

    def _per_coordinate(self, values: np.ndarray) -> np.ndarray:
        out = np.full(self.n, np.inf)
        for kind, _, iv, nv in self._segments:
            if kind != "planar":
                out[iv : iv + nv] = values[iv : iv + nv]
        out[out >= 1e300] = np.inf  # a root joint without limits gets the largest double
        return out

    # -- payload ------------------------------------------------------------

    #: the payload's centre of mass in the end-effector frame [m] (None: the frame's origin),
    #: set by :meth:`with_payload` with ``offset`` and kept by its later calls
    payload_offset: np.ndarray | None = None

    def with_payload(self, mass: float, offset: Sequence[float] | None = None) -> RobotModel:
        """A new robot with a point payload of ``mass`` [kg] at the end-effector frame.

        The payload is added to the inertia of the frame's parent joint at the frame's placement
        (``Inertia.act``). The original robot is untouched; ``with_payload(0)`` on any result
        returns the empty robot exactly (the payload is never subtracted, so there is no drift).

        ``offset`` [m] places the point mass at ``frame.placement * offset`` (its centre of
        mass in the end-effector frame) instead of the frame's origin; the new robot keeps it
        for its own ``with_payload`` calls. None: this robot's offset (the origin unless set).
        """
        mass = float(mass)
        if not math.isfinite(mass) or mass < 0.0:
            raise ModelError(f"payload mass must be a finite value >= 0 kg, got {mass}")
        empty = self._empty_model
        lever = self.payload_offset
        if offset is not None:
            lever = np.array(offset, dtype=float)
            if lever.shape != (3,) or not np.all(np.isfinite(lever)):
                raise ModelError(f"payload offset must be 3 finite numbers [m], got {offset}")
            if self.payload_offset is None or not np.array_equal(lever, self.payload_offset):
                empty = empty.copy()  # another grasp: no feed-forward shared with this robot's
        model = empty.copy()
        frame = model.frames[self.ee_frame_id]
        if mass > 0.0:
            point = pin.Inertia(mass, np.zeros(3) if lever is None else lever, np.zeros((3, 3)))
            model.inertias[frame.parentJoint] = model.inertias[
                frame.parentJoint
            ] + frame.placement.act(point)
        robot = self._sibling(model, empty, self.full_model, mass)
        if lever is not None:
            robot.payload_offset = lever
        return robot

    def with_inertias(self, model: pin.Model, full_model: pin.Model | None) -> RobotModel:
        """A new empty robot on other inertias: ``model`` (this robot's reduced model with its
        bodies' inertias changed, same joints and frames) and ``full_model`` (the same for the
        full model; None: none), visuals shared, no payload offset (perturbed plants,
        :mod:`dlcc_pin.uncertainty`)."""
        return self._sibling(model, model, full_model, 0.0)

    def _sibling(self, model, empty, full_model, mass: float) -> RobotModel:
        """A robot of this one's joints, frames and visuals on ``model`` (``empty``: the same
        without payload, ``mass`` [kg] its payload)."""
        robot = RobotModel(
            model,
            self.ee_frame,
            self.base,
            source=self.source,
            payload_mass=mass,
            empty_model=empty,
            full_model=full_model,
            locked=self.locked,
            missing_visuals=self.missing_visuals,
            visual_meshes=self.visual_meshes,
        )
        robot._visuals = self._visuals  # one geometry, built at most once, for all copies
        return robot

    # -- joints locked by the reduced model ------------------------------------------------

    @property
    def locked_names(self) -> tuple[str, ...]:
        """Joints locked by Pinocchio's reduced model (their torques: :meth:`locked_torques`)."""
        return tuple(self.locked)

    def _full_layout(self):
        """(full model with this payload, data, q template, per free joint (iq, iq_full, nq,
        iv, iv_full, nv), v indices of the locked joints) — built once per robot."""
        cached = self.__dict__.get("_full")
        if cached is not None:
            return cached
        full = self.full_model.copy()
        if self.payload_mass > 0.0:
            frame = full.frames[find_frame(full, self.ee_frame)]
            lever = np.zeros(3) if self.payload_offset is None else self.payload_offset
            point = pin.Inertia(self.payload_mass, lever, np.zeros((3, 3)))
            full.inertias[frame.parentJoint] = full.inertias[
                frame.parentJoint
            ] + frame.placement.act(point)
        q_ref = pin.neutral(full)
        for name, value in self.locked.items():
            jm = full.joints[full.getJointId(name)]
            if jm.nq == 1:
                q_ref[jm.idx_q] = value
            else:
                q_ref[jm.idx_q : jm.idx_q + 2] = (math.cos(value), math.sin(value))
        maps = []
        for j in range(1, self.model.njoints):
            jm, jf = self.model.joints[j], full.joints[full.getJointId(self.model.names[j])]
            maps.append((jm.idx_q, jf.idx_q, jm.nq, jm.idx_v, jf.idx_v, jm.nv))
        locked_v = [full.joints[full.getJointId(n)].idx_v for n in self.locked]
        cached = (full, full.createData(), q_ref, maps, np.array(locked_v, dtype=int))
        self.__dict__["_full"] = cached
        return cached

    def locked_torques(
        self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray
    ) -> np.ndarray:
        """Torques [N m or N] the locked joints must hold along a motion (paper Eq. 9 on the
        full model, locked joints at their values with zero rate and acceleration, the payload
        at the end-effector frame): inverse dynamics of the full model at its locked joints.

        Args:
            q, qdot, qddot: paper coordinates of this (reduced) robot, (K, n) or (n,).

        Returns:
            (K, n_locked) (or (n_locked,)), in the order of :attr:`locked_names`.
        """
        single = np.ndim(q) == 1
        Q, V, A = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qdot, qddot))
        if not self.locked or self.full_model is None:
            out = np.zeros((len(Q), 0))
            return out[0] if single else out
        full, data, q_ref, maps, locked_v = self._full_layout()
        out = np.empty((len(Q), len(locked_v)))
        qf = q_ref.copy()
        vf = np.zeros(full.nv)
        af = np.zeros(full.nv)
        for k in range(len(Q)):
            q_pin, v_pin = self.to_pinocchio(Q[k], V[k])
            a_pin = self.acceleration_to_pinocchio(Q[k], V[k], A[k])
            for iq, iqf, nq, iv, ivf, nv in maps:
                qf[iqf : iqf + nq] = q_pin[iq : iq + nq]
                vf[ivf : ivf + nv] = v_pin[iv : iv + nv]
                af[ivf : ivf + nv] = a_pin[iv : iv + nv]
            out[k] = pin.rnea(full, data, qf, vf, af)[locked_v]
        return out[0] if single else out

    def total_mass(self) -> float:
        """Total mass of the model including the payload [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    def neutral(self) -> np.ndarray:
        """The neutral configuration in paper coordinates."""
        q, _ = self.from_pinocchio(pin.neutral(self.model))
        return q

    def summary(self) -> str:
        """A short human-readable description of the model."""
        lines = [
            f"robot: {self.model.name} ({self.source})",
            f"base: {self.base.kind}"
            + (f" axis {self.base.axis}" if self.base.kind == "prismatic" else ""),
            f"coordinates (n_s = {self.n}): {', '.join(self.coordinate_names)}",
            f"end-effector frame: {self.ee_frame}",
            f"total mass: {self.total_mass():.3f} kg (payload {self.payload_mass:.3f} kg)",
        ]
        eff, vel = self.effort_limits(), self.velocity_limits()
        for i, name in enumerate(self.coordinate_names):
            if math.isfinite(eff[i]):
                lines.append(f"  {name}: effort {eff[i]:g}, velocity {vel[i]:g}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return (
            f"RobotModel({self.model.name!r}, base={self.base.kind!r}, n={self.n}, "
            f"ee_frame={self.ee_frame!r}, payload_mass={self.payload_mass})"
        )


@dataclass(frozen=True)
class Mounting:
    """How a URDF sits on its base, and which of its joints stay free (options of
    :func:`load_robot`).

    Attributes:
        mount: placement of the URDF's root link on the base joint (or in the world for a fixed
            base) [m, rotation]; None: identity (the root link at the base frame F).
        base_inertia: a rigid body carried by the base joint (the base's own mass [kg] and
            inertia [kg m^2], :class:`pinocchio.Inertia` about the base frame F); None: a
            massless base. Only with a planar or prismatic base.
        free_joints: keep only these URDF joints free and lock every other one (except the
            base) at its value in ``locked_joints``, else in ``initial``, else 0 (clipped into
            the joint's position limits); None: every joint not locked is free.
        initial: initial values [rad or m] by joint name, for ``free_joints``.
    """

    mount: pin.SE3 | None = None
    base_inertia: pin.Inertia | None = None
    free_joints: Sequence[str] | None = None
    initial: dict[str, float] | None = None

    @property
    def mounted(self) -> bool:
        """True when the URDF is placed on the base by :func:`pin.appendModel`."""
        return self.mount is not None or self.base_inertia is not None


def load_robot(
    source: str | Path,
    *,
    base: str | BaseSpec = "planar",
    axis: Sequence[float] | str = (1.0, 0.0, 0.0),
    ee_frame: str = "ee",
    package_dirs: Sequence[str | Path] | None = None,
    visuals: bool = True,
    locked_joints: dict[str, float] | None = None,
    mounting: Mounting | None = None,
    allow_outside_meshes: bool = False,
) -> RobotModel:
    """Load a URDF (or xacro, or an example-robot-data name) as a :class:`RobotModel`.

    Args:
        source: path to a ``.urdf`` / ``.urdf.xacro``, or ``"erd:NAME"`` / ``"NAME"`` for a robot
            shipped by example-robot-data (``"ur5"``, ``"panda"``...).
        base: ``"planar"``, ``"prismatic"`` or ``"fixed"`` (or a :class:`BaseSpec`).
        axis: direction of a prismatic base (a 3-vector or ``"x"``, ``"y"``, ``"z"``).
        ee_frame: name of the end-effector frame where the payload sits.
        package_dirs: folders to resolve ``package://`` mesh URIs (defaults found automatically).
        visuals: give the robot its visual geometry (for replays): built from the checked
            URDF when ``visual_model`` is first used, so that a robot only simulated never
            reads its meshes (a mesh Pinocchio cannot read is a :class:`ModelError` then).
        locked_joints: joints to lock at a value [rad or m] (Pinocchio's reduced model).
        mounting: how the URDF sits on the base and which joints stay free
            (:class:`Mounting`: mount pose, base body, free joints); default: the root link at
            the base frame F, a massless base, every joint not in ``locked_joints`` free.
        allow_outside_meshes: let visual mesh references leave the URDF's folder and the
            package folders it names (refused by default, see :mod:`dlcc_pin.urdf_check`).

    The URDF is judged first by :func:`dlcc_pin.urdf_check.check_urdf` (errors name the link or
    joint; missing visual meshes are one warning and the robot loads without them), and the
    mass matrix at the neutral configuration must be positive definite.
    """
    path, default_dirs = resolve_robot_source(source)
    if isinstance(axis, str):
        if axis not in AXIS_VECTORS:
            raise ModelError(
                f"prismatic axis {axis!r} unknown; valid: {', '.join(AXIS_VECTORS)} or a 3-vector"
            )
        axis = AXIS_VECTORS[axis]
    spec = (
        base if isinstance(base, BaseSpec) else BaseSpec(str(base), tuple(float(a) for a in axis))
    )
    dirs = [str(d) for d in (package_dirs or [])] + default_dirs
    m = mounting or Mounting()
    check = inspect_urdf(
        path,
        package_dirs=dirs,
        allow_outside_meshes=allow_outside_meshes,
        locked_joints=tuple(locked_joints or ()),
        free_joints=m.free_joints,
    )
    root = spec.root_joint()
    if m.base_inertia is not None and root is None:
        raise ModelError("a base mass/inertia needs a planar or prismatic base, not 'fixed'")

    def assemble(with_visuals: bool):
        """(model, visual model or None, model before the locks, the locks)."""
        model, geometry = _build_models(
            check, path, dirs, root if not m.mounted else None, with_visuals
        )
        if m.mounted:
            model, geometry = _mount(model, geometry, root, m.mount, m.base_inertia)
        locks = locked_joints
        if m.free_joints is not None:
            locks = _locks_for_free_joints(model, m.free_joints, locked_joints, m.initial)
        full_model = model
        if locks:
            model, geometry = _lock_joints(model, geometry, locks)
        return model, geometry, full_model, locks

    model, _, full_model, locks = assemble(False)
    check_bodies(model, path)
    _check_mass_matrix(model, path)
    return RobotModel(
        model,
        ee_frame,
        spec,
        # the same assembly again, meshes read, when first used (a replay)
        visual_model=(lambda: assemble(True)[1]) if visuals else None,
        visual_meshes=check.visual_meshes() if visuals else (),
        source=path,
        full_model=full_model if locks else None,
        locked={k: float(v) for k, v in (locks or {}).items()},
        missing_visuals=check.missing_visuals,
    )


class _LazyGeometry:
    """A visual geometry given built, or as a function building it on the first :meth:`get`."""

    def __init__(self, value: pin.GeometryModel | Callable[[], pin.GeometryModel] | None):
        self._build = value if callable(value) else None
        self._value = None if callable(value) else value

    def get(self) -> pin.GeometryModel | None:
        if self._build is not None:
            self._value, self._build = self._build(), None
        return self._value


def _build_models(check: UrdfCheck, path: Path, dirs: list[str], root, visuals: bool):
    """Pinocchio's kinematic model (on ``root``, or without a root joint) and, if asked, its
    visual geometry, from the pre-checked URDF text; their errors as :class:`ModelError`."""
    try:
        model = (
            pin.buildModelFromXML(check.text, root)
            if root is not None
            else pin.buildModelFromXML(check.text)
        )
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with its own text
        raise ModelError(
            f"Pinocchio cannot build a model from {path}: {terminal_line(str(exc))}"
        ) from exc
    if not visuals:
        return model, None
    try:
        visual_model = pin.buildGeomFromUrdfString(
            model, check.visual_text, pin.GeometryType.VISUAL, package_dirs=dirs
        )
    except Exception as exc:
        raise ModelError(
            f"cannot load the visual geometry of {path}: {terminal_line(str(exc))}"
        ) from exc
    return model, visual_model


def _mount(model, visual_model, root, mount, base_inertia):
    """The URDF model placed on a base: ``root`` joint (or the world when None), an optional
    base body, the URDF's root link at ``mount`` (``pin.appendModel``)."""
    base = pin.Model()
    frame = 0  # the universe
    if root is not None:
        jid = base.addJoint(0, root, pin.SE3.Identity(), "root_joint")
        base.addJointFrame(jid)
        if base_inertia is not None:
            if not (base_inertia.mass >= 0.0 and np.all(np.isfinite(base_inertia.inertia))):
                raise ModelError(f"base inertia must have mass >= 0 kg, got {base_inertia}")
            base.appendBodyToJoint(jid, base_inertia, pin.SE3.Identity())
        frame = base.addFrame(
            pin.Frame("base_mount", jid, 0, pin.SE3.Identity(), pin.FrameType.BODY)
        )
    placement = pin.SE3.Identity() if mount is None else mount
    if visual_model is None:
        mounted, visuals = pin.appendModel(base, model, frame, placement), None
    else:
        mounted, visuals = pin.appendModel(
            base, model, pin.GeometryModel(), visual_model, frame, placement
        )
    mounted.name = model.name  # appendModel drops it (dlcc check, result.json print it)
    return mounted, visuals


def mount_placement(xyz: Sequence[float] = (0.0, 0.0, 0.0),
                    rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> pin.SE3:
    """``pin.SE3`` from a translation [m] and roll-pitch-yaw angles [rad] (R = Rz Ry Rx)."""
    return pin.SE3(pin.rpy.rpyToMatrix(*map(float, rpy)), np.asarray(xyz, dtype=float))


def base_body_inertia(mass: float, com: Sequence[float] = (0.0, 0.0, 0.0),
                      inertia: Sequence[float] | None = None) -> pin.Inertia:
    """``pin.Inertia`` of a base body: ``mass`` [kg], centre of mass ``com`` [m] in the base
    frame F, rotational inertia about the centre of mass [kg m^2] as the diagonal
    ``(ixx, iyy, izz)`` or a 3x3 matrix (default zero: a point mass)."""
    if not (math.isfinite(mass) and mass >= 0.0):
        raise ModelError(f"base mass must be a finite value >= 0 kg, got {mass}")
    I = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, dtype=float)
    if I.shape == (3,):
        I = np.diag(I)
    if I.shape != (3, 3) or not np.all(np.isfinite(I)) or np.any(np.linalg.eigvalsh(
            0.5 * (I + I.T)) < -1e-12):
        raise ModelError(
            f"base inertia must be (ixx, iyy, izz) or a symmetric positive semi-definite 3x3 "
            f"matrix [kg m^2], got {np.asarray(inertia).tolist()}"
        )
    return pin.Inertia(float(mass), np.asarray(com, dtype=float), 0.5 * (I + I.T))


def _locks_for_free_joints(model, free, locked, initial) -> dict[str, float]:
    """Every URDF joint but the base and ``free`` locked (at locked, else initial, else 0)."""
    names = [n for n in model.names[1:] if n != "root_joint"]
    unknown = [n for n in free if n not in names]
    if unknown:
        raise UnknownNameError("joint", unknown[0], names)
    locked = dict(locked or {})
    clash = sorted(set(free) & set(locked))
    if clash:
        raise ModelError(f"joints {clash} are both free and locked; choose one")
    initial = initial or {}
    for n in names:
        if n not in free and n not in locked:
            jm = model.joints[model.getJointId(n)]
            value = float(initial.get(n, 0.0))
            if n not in initial and jm.nq == 1:  # 0 clipped into the joint's range
                lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
                value = float(min(max(value, lo), hi)) if lo <= hi else value
            locked[n] = value
    return locked
def inspect_urdf(
    source: str | Path,
    *,
    package_dirs: Sequence[str | Path] | None = None,
    allow_outside_meshes: bool = False,
    locked_joints: Sequence[str] = (),
    free_joints: Sequence[str] | None = None,
    warn: bool = True,
) -> UrdfCheck:
    """Run the URDF pre-check (:func:`dlcc_pin.urdf_check.check_urdf`) on a robot source (a
    ``.urdf``, a ``.xacro`` expanded in memory, or an example-robot-data name) without building
    a Pinocchio model: its joints, links, and resolved visual meshes."""
    path, default_dirs = resolve_robot_source(source)
    dirs = [str(d) for d in (package_dirs or [])]
    dirs += [d for d in default_dirs if d not in dirs]
    text = _expand_xacro(path) if path.suffix == ".xacro" else None
    return check_urdf(
        path,
        text,
        package_dirs=dirs,
        allow_outside_meshes=allow_outside_meshes,
        locked_joints=locked_joints,
        free_joints=free_joints,
        warn=warn,
    )


def _lock_joints(model, visual_model, locked: dict[str, float]):
    """Lock joints at given values with ``pin.buildReducedModel``."""
    q_ref = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        if not model.existJointName(name):
            raise UnknownNameError("joint", name, list(model.names[1:]))
        jid = model.getJointId(name)
        jm = model.joints[jid]
        if jm.nq == 1:
            q_ref[jm.idx_q] = float(value)
        elif jm.nq == 2 and jm.nv == 1:
            q_ref[jm.idx_q : jm.idx_q + 2] = (math.cos(value), math.sin(value))
        else:
            raise ModelError(
                f"joint {name!r} has {jm.nq} coordinates and cannot be locked at a value"
            )
        ids.append(jid)
    if visual_model is not None:
        model, visual_model = pin.buildReducedModel(model, visual_model, ids, q_ref)
    else:
        model = pin.buildReducedModel(model, ids, q_ref)
    return model, visual_model


__all__ = [
    "AXIS_VECTORS",
    "BASE_TYPES",
    "BaseSpec",
    "RobotModel",
    "base_body_inertia",
    "example_robot_data_share",
    "example_robot_names",
    "inspect_urdf",
    "load_robot",
    "mount_placement",
    "resolve_robot_source",
]
