"""Model uncertainty: the ``[uncertainty]`` table, its interval box and the perturbed plants.

A real robot differs from its URDF: link masses and inertias by a few percent, each motor's
stall torque and no-load speed from unit to unit, and a grasped part is never centred on the
end-effector frame. ``[uncertainty]`` (:class:`UncertaintySpec`) states those tolerances as
intervals; :class:`UncertaintyBox` turns them into a box of k uncertain parameters for one
study (link names checked against the model, motor widths against the ``q_nr`` joints); a point
of the box is a :class:`PlantParameters`, and :func:`perturbed_robot` and
:func:`perturbed_motors` build that plant, the nominal model untouched.

**Links.** A link is a URDF link with mass: Pinocchio merges the links that fixed (or locked)
joints attach into the body of their parent joint and keeps each merged link's inertia on the
fixed joint's frame (``Frame.inertia``); the link a joint moves is the rest of its body.
:func:`link_inertias` splits every body back into its links, :func:`perturbed_robot` scales
each link's mass by ``a`` and its rotational inertia about its own centre of mass by ``b``
(``pin.Inertia(a m, c, b I_c)``: the centre of mass kept) and sums the bodies again, in the
reduced model and in the full one (locked joints' torques).

**Payload offset.** The payload is a point mass at ``frame.placement * c`` instead of the
frame's origin, ``c`` in the end-effector frame [m] (:meth:`RobotModel.with_payload` with
``offset``); the perturbed robot keeps it for every payload it is given.

**Motors.** The stall torque of joint j times ``s_j`` (its peak too: a motor's torque constant
scales every torque it gives per ampere) and its no-load speed times ``w_j``.

**Friction.** ``friction`` is read and recorded but not yet used: every plant keeps the
nominal joint friction (:mod:`dlcc_pin.friction`) in this version.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .errors import ScenarioError
from .motor import MotorEnvelope
from .robot import RobotModel
from .spec import Spec, Table, TableReader

#: defaults of the sampling parameters (1 % / 1 %: N = 459 plants)
DEFAULT_EPSILON = 0.01
DEFAULT_DELTA = 0.01

_AXES = ("x", "y", "z")


def sample_count(epsilon: float, delta: float) -> int:
    """N = ceil(ln(delta) / ln(1 - epsilon)): with N independent plants all feasible at a
    payload, P(a plant drawn the same way fails there) <= epsilon with confidence 1 - delta
    (459 for 1 % / 1 %)."""
    if not (0.0 < epsilon < 1.0 and 0.0 < delta < 1.0):
        raise ScenarioError(f"epsilon and delta must be in (0, 1), found {epsilon}, {delta}")
    return math.ceil(math.log(delta) / math.log1p(-epsilon) - 1e-12)


def epsilon_for(samples: int, delta: float) -> float:
    """The epsilon that ``samples`` plants give at confidence 1 - delta: 1 - delta^(1/N)."""
    return 1.0 - delta ** (1.0 / samples)


# --- the table --------------------------------------------------------------------------------


def _relative(t: TableReader, key: str, *, table: bool) -> float | Table | tuple[float, ...]:
    """A relative half-width in [0, 1): a number, or (``table``) link name -> number, or
    (else) a list with one per ``q_nr`` joint."""
    if not t.has(key):
        t.raw(key)
        return 0.0
    value = t.raw(key)
    what = "link name -> number" if table else "a list, one per q_nr joint"

    def check(v, where: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise t.error(where, f"must be a number in [0, 1) (relative), or {what}; found "
                          f"{v!r}")
        if not 0.0 <= v < 1.0:
            raise t.error(where, f"must be in [0, 1) (a relative half-width: 0.05 is +-5 %), "
                          f"found {v:g}")
        return float(v)

    if table and isinstance(value, Mapping):
        return Table({str(k): check(v, f"{key}.{k}") for k, v in value.items()})
    if not table and isinstance(value, (list, tuple)):
        if not value:
            raise t.error(key, "must not be an empty list")
        return tuple(check(v, key) for v in value)
    return check(value, key)


def _offset_box(t: TableReader) -> tuple[tuple[float, float], ...]:
    """``payload_offset``: a half-width [m] on every axis, three half-widths, or three
    ``[low, high]`` pairs, in the end-effector frame."""
    key = "payload_offset"
    if not t.has(key):
        t.raw(key)
        return ((0.0, 0.0),) * 3
    value = t.raw(key)
    bad = t.error(key, "must be a half-width >= 0 [m], a list of 3 half-widths or 3 [low, high] "
                  f"pairs in the end-effector frame; found {value!r}")

    def num(v) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise bad
        return float(v)

    if not isinstance(value, (list, tuple)):
        h = num(value)
        pairs = [(-h, h)] * 3
    elif len(value) != 3:
        raise t.error(key, f"must have 3 entries (x, y, z), found {len(value)}")
    elif all(isinstance(v, (list, tuple)) for v in value):
        if not all(len(v) == 2 for v in value):
            raise bad
        pairs = [(num(lo), num(hi)) for lo, hi in value]
    else:
        pairs = [(-num(h), num(h)) for h in value]
    for axis, (lo, hi) in zip(_AXES, pairs, strict=True):
        if lo > hi:
            raise t.error(key, f"axis {axis}: low {lo:g} m above high {hi:g} m")
    return tuple((float(lo) + 0.0, float(hi) + 0.0) for lo, hi in pairs)


@dataclass(frozen=True)
class UncertaintySpec(Spec):
    """``[uncertainty]``: the intervals of the uncertain model and the sampling parameters.

    Attributes:
        mass: relative half-width of every link's mass (0.05: within +-5 %), a number for
            the links of ``links`` (default: every link with mass), or a table link -> width.
        inertia: the same for every link's rotational inertia about its centre of mass.
        links: the links a number ``mass`` / ``inertia`` applies to (empty: every link with
            mass).
        payload_offset: the box of the payload's centre of mass in the end-effector frame,
            three ``(low, high)`` pairs [m].
        stall_torque, no_load_speed: relative half-widths of the ``q_nr`` motors' stall
            torques and no-load speeds (one number, or one per joint in the order of
            ``[task] joints``).
        friction: relative half-width of the joints' friction coefficients; reserved, not
            yet used (every plant keeps the nominal friction in this version).
        epsilon, delta: the sampled figure's violation probability and confidence 1 - delta.
        seed: the random generator's seed of the sampled plants.
    """

    mass: float | Table = 0.0
    inertia: float | Table = 0.0
    links: tuple[str, ...] = ()
    payload_offset: tuple[tuple[float, float], ...] = ((0.0, 0.0),) * 3
    stall_torque: float | tuple[float, ...] = 0.0
    no_load_speed: float | tuple[float, ...] = 0.0
    friction: float = 0.0
    epsilon: float = DEFAULT_EPSILON
    delta: float = DEFAULT_DELTA
    seed: int = 0

    @classmethod
    def from_table(cls, t: TableReader) -> UncertaintySpec:
        """Read and validate ``[uncertainty]`` (every error names the field)."""
        out = cls(
            mass=_relative(t, "mass", table=True),
            inertia=_relative(t, "inertia", table=True),
            links=t.strings("links"),
            payload_offset=_offset_box(t),
            stall_torque=_relative(t, "stall_torque", table=False),
            no_load_speed=_relative(t, "no_load_speed", table=False),
            friction=t.number("friction", 0.0, nonneg=True),
            epsilon=t.number("epsilon", DEFAULT_EPSILON, positive=True),
            delta=t.number("delta", DEFAULT_DELTA, positive=True),
            seed=t.integer("seed", 0),
        )
        t.finish()
        for key in ("epsilon", "delta"):
            if not getattr(out, key) < 1.0:
                raise t.error(key, f"must be in (0, 1), found {getattr(out, key):g}")
        if out.friction >= 1.0:
            raise t.error("friction", f"must be in [0, 1) (relative), found {out.friction:g}")
        if out.links:
            if len(set(out.links)) != len(out.links):
                raise t.error("links", f"names a link twice: {list(out.links)}")
            for key in ("mass", "inertia"):
                if isinstance(getattr(out, key), Table):
                    raise t.error("links", f"applies to a number {key}; a table {key} names "
                                  "its links itself")
        return out

    @property
    def samples(self) -> int:
        """N of the sampled figure (:func:`sample_count`)."""
        return sample_count(self.epsilon, self.delta)


# --- links of a Pinocchio model ---------------------------------------------------------------


@dataclass(frozen=True)
class LinkInertia:
    """One URDF link inside a Pinocchio body: its ``name``, the ``joint`` whose body carries
    it, the fixed-joint ``frame`` (index) that keeps its inertia (None: the joint's own link)
    and its ``inertia`` in the joint's frame."""

    name: str
    joint: int
    frame: int | None
    inertia: pin.Inertia


def link_inertias(model: pin.Model) -> dict[str, LinkInertia]:
    """Every link of ``model`` by name, its inertia in its joint's frame (module docstring):
    the links kept on fixed-joint frames, and for each joint the rest of its body."""
    body_of: dict[int, str] = {}  # frame index -> the link (BODY frame) it leads to
    for f in model.frames:
        if f.type == pin.FrameType.BODY:
            body_of.setdefault(f.parentFrame, f.name)
    out: dict[str, LinkInertia] = {}
    rest = [pin.Inertia(model.inertias[j]) for j in range(model.njoints)]
    for i, f in enumerate(model.frames):
        if f.type == pin.FrameType.FIXED_JOINT and f.inertia.mass > 0.0:
            placed = f.placement.act(f.inertia)
            rest[f.parentJoint] = rest[f.parentJoint] - placed
            name = body_of.get(i, f.name)
            out[name] = LinkInertia(name, f.parentJoint, i, placed)
    for j in range(1, model.njoints):
        frame = next((i for i, f in enumerate(model.frames)
                      if f.type == pin.FrameType.JOINT and f.parentJoint == j), None)
        name = body_of.get(frame, model.names[j])
        if rest[j].mass > 1e-12:
            out[name] = LinkInertia(name, j, None, rest[j])
    return out


def _scaled(inertia: pin.Inertia, a: float, b: float) -> pin.Inertia:
    """``inertia`` with its mass times ``a`` and its rotational inertia about its centre of mass
    times ``b``, the centre of mass kept."""
    return pin.Inertia(a * inertia.mass, inertia.lever.copy(), b * inertia.inertia)


def _scaled_model(model: pin.Model, mass: Mapping[str, float],
                  inertia: Mapping[str, float]) -> pin.Model:
    """A copy of ``model`` with its links scaled (:func:`_scaled`), each body summed again."""
    out = model.copy()
    links = link_inertias(model)
    factors = {n: (float(mass.get(n, 1.0)), float(inertia.get(n, 1.0))) for n in links}
    # only the bodies with a scaled link are summed again: factors 1 leave the model exact
    touched = {links[n].joint for n, ab in factors.items() if ab != (1.0, 1.0)}
    bodies = {j: pin.Inertia.Zero() for j in touched}
    for link in links.values():
        if link.joint not in touched:
            continue
        placed = _scaled(link.inertia, *factors[link.name])
        bodies[link.joint] = bodies[link.joint] + placed
        if link.frame is not None:
            f = out.frames[link.frame]
            f.inertia = f.placement.actInv(placed)
    for j, body in bodies.items():
        out.inertias[j] = body
    return out


def perturbed_robot(
    robot: RobotModel,
    mass: Mapping[str, float] | None = None,
    inertia: Mapping[str, float] | None = None,
    offset: Sequence[float] | None = None,
) -> RobotModel:
    """A new empty robot: each link's mass times ``mass[link]`` and its rotational inertia
    about its centre of mass times ``inertia[link]`` (factors, 1 for links not named; the
    centre of mass kept), in the reduced and the full model, and every payload it is given
    at ``offset`` [m] in the end-effector frame (None: at the frame's origin). ``robot`` is
    untouched (its payload, if any, is not carried over)."""
    mass, inertia = dict(mass or {}), dict(inertia or {})
    known = link_inertias(robot._empty_model)
    for name in (*mass, *inertia):
        if name not in known:
            raise ScenarioError(f"unknown link {name!r}; links with mass: {', '.join(known)}",
                                "uncertainty.links")
    empty = _scaled_model(robot._empty_model, mass, inertia)
    full = None if robot.full_model is None else _scaled_model(robot.full_model, mass, inertia)
    out = robot.with_inertias(empty, full)
    return out if offset is None else out.with_payload(0.0, offset=offset)


def perturbed_motors(motors: MotorEnvelope, stall: Sequence[float] | float = 1.0,
                     no_load: Sequence[float] | float = 1.0) -> MotorEnvelope:
    """The envelope with each stall torque times ``stall[j]`` (the peak torque too) and each
    no-load speed times ``no_load[j]`` (factors > 0; one number: every joint)."""
    s = np.broadcast_to(np.asarray(stall, dtype=float), motors.stall_torque.shape)
    w = np.broadcast_to(np.asarray(no_load, dtype=float), motors.no_load_speed.shape)
    return MotorEnvelope(motors.stall_torque * s, motors.no_load_speed * w, motors.names,
                         motors.peak_torque * s)


# --- the box of one study ---------------------------------------------------------------------


@dataclass(frozen=True)
class PlantParameters:
    """One plant of the box: factors by link (``mass``, ``inertia``), by ``q_nr`` joint
    (``stall_torque``, ``no_load_speed``), and the payload's ``offset`` [m]."""

    mass: dict[str, float] = field(default_factory=dict)
    inertia: dict[str, float] = field(default_factory=dict)
    stall_torque: tuple[float, ...] = ()
    no_load_speed: tuple[float, ...] = ()
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def to_dict(self) -> dict:
        """JSON-ready (factors and the offset [m])."""
        return {
            "mass_factor": dict(self.mass),
            "inertia_factor": dict(self.inertia),
            "stall_torque_factor": list(self.stall_torque),
            "no_load_speed_factor": list(self.no_load_speed),
            "payload_offset_m": list(self.offset),
        }


@dataclass(frozen=True)
class UncertaintyBox:
    """The k uncertain parameters of one study (zero-width intervals left out).

    Attributes:
        names: one per parameter, ``"mass:link1"``, ``"inertia:link1"``,
            ``"stall_torque:joint1"``, ``"no_load_speed:joint1"``, ``"payload_offset:x"``.
        low, high: the interval of each (factors; the offset in m).
        joints: the ``q_nr`` joints (the motors' order).
        spec: the table it came from.
    """

    names: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    joints: tuple[str, ...]
    spec: UncertaintySpec

    @classmethod
    def build(cls, spec: UncertaintySpec, robot: RobotModel, joints: Sequence[str],
              source: str | None = None) -> UncertaintyBox:
        """The box of ``spec`` for ``robot`` and its ``q_nr`` ``joints`` (the link names and
        the motor lists checked; errors name the field)."""
        links = link_inertias(robot._empty_model)
        valid = ", ".join(links)
        for name in spec.links:
            if name not in links:
                raise ScenarioError(f"unknown link {name!r}; links with mass: {valid}",
                                    "uncertainty.links", source)
        names: list[str] = []
        bounds: list[tuple[float, float]] = []
        for kind in ("mass", "inertia"):
            value = getattr(spec, kind)
            if isinstance(value, Table):
                for name in value:
                    if name not in links:
                        raise ScenarioError(f"unknown link {name!r}; links with mass: {valid}",
                                            f"uncertainty.{kind}.{name}", source)
                widths = dict(value)
            else:
                widths = {n: value for n in (spec.links or links)}
            for name, r in widths.items():
                if r > 0.0:
                    names.append(f"{kind}:{name}")
                    bounds.append((1.0 - r, 1.0 + r))
        for kind in ("stall_torque", "no_load_speed"):
            value = getattr(spec, kind)
            if isinstance(value, tuple) and len(value) != len(joints):
                raise ScenarioError(
                    f"{len(value)} widths given for {len(joints)} joints ({', '.join(joints)}): "
                    "give one number, or one per q_nr joint", f"uncertainty.{kind}", source)
            widths = value if isinstance(value, tuple) else (value,) * len(joints)
            for name, r in zip(joints, widths, strict=True):
                if r > 0.0:
                    names.append(f"{kind}:{name}")
                    bounds.append((1.0 - r, 1.0 + r))
        for axis, (lo, hi) in zip(_AXES, spec.payload_offset, strict=True):
            if hi > lo:
                names.append(f"payload_offset:{axis}")
                bounds.append((lo, hi))
        arr = np.array(bounds, dtype=float).reshape(-1, 2)
        return cls(tuple(names), arr[:, 0].copy(), arr[:, 1].copy(), tuple(joints), spec)

    @property
    def size(self) -> int:
        """k, the number of uncertain parameters."""
        return len(self.names)

    @property
    def nominal(self) -> np.ndarray:
        """The nominal point: factors 1, the offset 0 [m] (clipped into its box: a box that
        does not hold the frame's origin has no nominal offset)."""
        offset = np.array([n.startswith("payload_offset:") for n in self.names], dtype=bool)
        return np.where(offset, np.clip(0.0, self.low, self.high), 1.0)

    def plant(self, x: Sequence[float]) -> PlantParameters:
        """The plant at parameter values ``x`` (k,), in the order of :attr:`names`; an offset
        axis outside the box (zero width) takes the box's value."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.size,):
            raise ScenarioError(f"a plant needs {self.size} parameter values, found {x.shape}")
        mass: dict[str, float] = {}
        inertia: dict[str, float] = {}
        stall = dict.fromkeys(self.joints, 1.0)
        no_load = dict.fromkeys(self.joints, 1.0)
        offset = [0.5 * (lo + hi) for lo, hi in self.spec.payload_offset]
        for name, v in zip(self.names, x, strict=True):
            kind, _, what = name.partition(":")
            if kind == "mass":
                mass[what] = float(v)
            elif kind == "inertia":
                inertia[what] = float(v)
            elif kind == "stall_torque":
                stall[what] = float(v)
            elif kind == "no_load_speed":
                no_load[what] = float(v)
            else:
                offset[_AXES.index(what)] = float(v)
        return PlantParameters(mass, inertia, tuple(stall.values()), tuple(no_load.values()),
                               tuple(float(v) for v in offset))

    def sample(self, count: int, seed: int | None = None) -> np.ndarray:
        """``count`` points drawn uniformly and independently in the box, (count, k)
        (``numpy.random.default_rng(seed)``, default the table's seed)."""
        rng = np.random.default_rng(self.spec.seed if seed is None else seed)
        return self.low + (self.high - self.low) * rng.random((count, self.size))

    def corners(self) -> np.ndarray:
        """The 2^k vertices of the box, (2^k, k) (refused past k = 20)."""
        if self.size > 20:
            raise ScenarioError(f"{self.size} uncertain parameters have 2^{self.size} corners; "
                                "too many to list")
        bits = (np.arange(2 ** self.size)[:, None] >> np.arange(self.size)[None, :]) & 1
        return np.where(bits == 1, self.high, self.low)

    def to_dict(self) -> dict:
        """JSON-ready: the parameters and their intervals."""
        return {
            "parameters": [
                {"name": n, "low": float(lo), "high": float(hi)}
                for n, lo, hi in zip(self.names, self.low, self.high, strict=True)
            ],
            "size": self.size,
        }


def build_plant(robot: RobotModel, motors: MotorEnvelope,
                p: PlantParameters) -> tuple[RobotModel, MotorEnvelope]:
    """The perturbed empty robot and motor envelope of plant ``p``."""
    offset = None if not any(p.offset) else p.offset
    r = perturbed_robot(robot, p.mass, p.inertia, offset)
    m = perturbed_motors(motors, p.stall_torque or 1.0, p.no_load_speed or 1.0)
    return r, m


__all__ = [
    "DEFAULT_DELTA",
    "DEFAULT_EPSILON",
    "LinkInertia",
    "PlantParameters",
    "UncertaintyBox",
    "UncertaintySpec",
    "build_plant",
    "epsilon_for",
    "link_inertias",
    "perturbed_motors",
    "perturbed_robot",
    "sample_count",
]
