"""The URDF pre-check in front of Pinocchio: yourdfpy reads the file, this module judges it.

Pinocchio's URDF parser (urdfdom) reports a broken element as "does not contain a valid URDF
model" and prints the culprit only on its own stderr; it also accepts physically impossible
bodies (an infinite mass, a non positive-definite inertia) that later surface as NaN or a
singular mass matrix deep inside a simulation. :func:`check_urdf` runs first and refuses, with
one message naming the file and the ``link '...'`` or ``joint '...'`` at fault:

- XML that is not well formed (with its line), a root that is not ``<robot>``, entity
  declarations (an XML entity can pull in any file of the machine);
- what yourdfpy's parser cannot read or its validator reports (``URDF.load`` /
  ``URDF.validate``), located element by element;
- structure: duplicate names, a joint whose parent or child link does not exist, a link with
  two parents, no single root;
- physics: masses finite and >= 0 [kg]; inertia tensors finite, positive semi-definite, with
  the rigid bodies Pinocchio assembles from them too; every body a non-fixed joint moves
  (the joint's child with the links fixed to it and everything below) has a total mass > 0;
  joint axes finite and non-zero, origins finite, limits not NaN, ``lower <= upper``, effort and
  velocity >= 0.

A link whose three positive principal moments break the triangle inequality ``I1 + I2 >= I3`` is
one warning (:class:`UrdfWarning`), not an error: such tensors are common in CAD exports
(example-robot-data's PR2, Allegro hand, Romeo) and keep the dynamics well defined; a zero
moment marks an idealised planar or slender body (the paper's base gives only Izz).

Visual meshes are resolved by :class:`MeshResolver`, the filename handler also given to
yourdfpy: lookups stay inside the URDF's folder, the ROS package that holds it (the nearest
folder with a ``package.xml``) and the package folders its ``package://NAME/`` references name
(``NAME`` found in the package directories given, e.g. example-robot-data's ``share`` folder, or
as a folder called ``NAME`` above the URDF). A reference outside them (``../../x``,
``package://../..``, an absolute path elsewhere, another URI scheme) is refused unless
``allow_outside_meshes`` is set. A visual mesh whose file does not exist is dropped from the
geometry with one warning (:class:`MissingMeshWarning`); collision meshes are never loaded.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import io
import json
import math
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from . import cache, errors
from .errors import (
    DlccWarning,
    MeshOutsideError,
    MissingMeshWarning,
    UrdfError,
    UrdfWarning,
)
from .text import first_few, quote

#: the largest URDF read [bytes]; real robots are well below 1 MB
MAX_URDF_BYTES = 64 * 1024 * 1024
_PACKAGE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*")
_MOVING = ("revolute", "continuous", "prismatic", "floating", "planar")


# --- mesh references ------------------------------------------------------------------------------


def _inside(path: Path, root: Path) -> bool:
    return path.is_relative_to(root)


class MeshResolver:
    """Map a URDF mesh reference to a file, confined to the folders the URDF may read.

    Usable as yourdfpy's ``filename_handler`` (``f(str) -> str``). ``resolve(ref)`` returns the
    resolved absolute :class:`~pathlib.Path` (which may not exist) or raises
    :class:`MeshOutsideError`. ``package_dirs`` are folders holding package folders (ROS
    ``package://NAME/...`` is ``DIR/NAME/...``).
    """

    def __init__(
        self,
        urdf_path: str | Path,
        package_dirs: Sequence[str | Path] = (),
        *,
        allow_outside: bool = False,
    ):
        self.urdf_path = Path(urdf_path)
        self.folder = self.urdf_path.resolve().parent
        self.package_dirs = tuple(Path(d).expanduser().resolve() for d in package_dirs)
        self.allow_outside = allow_outside
        own = next(
            (p for p in (self.folder, *self.folder.parents) if (p / "package.xml").is_file()), None
        )
        self.roots: list[Path] = [self.folder] + ([own] if own is not None else [])

    def __call__(self, fname: str) -> str:
        return str(self.resolve(fname))

    def _refuse(self, ref: str, why: str, element: str | None) -> MeshOutsideError:
        return MeshOutsideError(
            self.urdf_path,
            element,
            f"mesh {quote(ref)} {why}; meshes are read only inside "
            + ", ".join(str(r) for r in self.roots)
            + " and the package folders the URDF names (allow_outside_meshes = true in [robot], "
            "or --allow-outside-meshes for dlcc info, lifts this)",
        )

    def package_root(self, name: str) -> Path | None:
        """The folder of ROS package ``name``: ``DIR/name`` for a package directory, else a
        folder called ``name`` above the URDF."""
        for d in self.package_dirs:
            if (d / name).is_dir():
                return (d / name).resolve()
        for p in (self.folder, *self.folder.parents):
            if p.name == name:
                return p
        return None

    def resolve(self, ref: str, element: str | None = None) -> Path:
        """The file that mesh reference ``ref`` names (see the class docstring)."""
        ref = ref.strip()
        root: Path | None = None
        if ref.startswith("package://"):
            name, _, rest = ref[len("package://") :].lstrip("/").partition("/")
            if not _PACKAGE_NAME.fullmatch(name) or name in (".", ".."):
                raise self._refuse(
                    ref, f"names no package ({quote(name)} is not a package name)", element
                )
            root = self.package_root(name)
            if root is None:
                # unknown package: a missing file (warned), looked for nowhere outside
                return self.folder / "<unresolved package>" / name / rest
            target = (root / rest).resolve()
        elif ref.startswith("file://"):
            target = Path(ref[len("file://") :]).expanduser().resolve()
        elif "://" in ref:
            raise self._refuse(ref, "uses a URI scheme other than package:// and file://", element)
        else:
            target = (self.folder / Path(ref).expanduser()).resolve()
        if self.allow_outside:
            return target
        allowed = [*self.roots, *([root] if root is not None else [])]
        if not any(_inside(target, r) for r in allowed):
            raise self._refuse(ref, f"resolves to {target}, outside the robot's folders", element)
        return target


# --- the report ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class UrdfJoint:
    """One joint as written in the URDF (limits in [rad] or [m], [N m] or [N], [rad/s] or [m/s];
    ``None`` when not given)."""

    name: str
    type: str
    parent: str
    child: str
    axis: tuple[float, float, float]
    lower: float | None = None
    upper: float | None = None
    effort: float | None = None
    velocity: float | None = None


@dataclass(frozen=True)
class UrdfCheck:
    """What :func:`check_urdf` found: the robot's links and joints, the text Pinocchio should
    build the model from (``text``) and its visual geometry from (``visual_text``: every visual
    mesh replaced by its resolved absolute path, missing ones removed)."""

    path: Path
    name: str
    links: tuple[str, ...]
    joints: tuple[UrdfJoint, ...]
    text: str
    visual_text: str
    missing_visuals: tuple[tuple[str, str], ...] = ()

    def visual_meshes(self) -> tuple[str, ...]:
        """The mesh files of the visual geometry (absolute paths, as in ``visual_text``)."""
        root = etree.fromstring(self.visual_text.encode())
        return tuple(
            str(mesh.get("filename"))
            for visual in root.iter("visual")
            for mesh in visual.iter("mesh")
        )

    def listing(self) -> list[str]:
        """Lines for ``dlcc info``: the joints (type, parent -> child, axis, limits) and the
        links."""
        lines = [f"urdf {self.path} (robot {quote(self.name)})"]
        lines.append(f"joints ({len(self.joints)}):")
        for j in self.joints:
            text = f"  {quote(j.name)} {j.type}: {quote(j.parent)} -> {quote(j.child)}"
            if j.type in ("revolute", "continuous", "prismatic"):
                text += " axis (" + " ".join(f"{a:g}" for a in j.axis) + ")"
            if j.lower is not None and j.upper is not None and j.type != "continuous":
                text += f", position [{j.lower:g}, {j.upper:g}]"
            if j.effort is not None:
                text += f", effort {j.effort:g}"
            if j.velocity is not None:
                text += f", velocity {j.velocity:g}"
            lines.append(text)
        lines.append(f"links ({len(self.links)}): " + ", ".join(quote(n) for n in self.links))
        if self.missing_visuals:
            lines.append(f"missing visual meshes: {len(self.missing_visuals)}")
        return lines


def _read(path: Path, text: str | bytes | None) -> bytes:
    if text is not None:
        return text.encode() if isinstance(text, str) else text
    try:
        size = path.stat().st_size
        if size > MAX_URDF_BYTES:
            raise UrdfError(path, None, f"file is {size} bytes; the limit is {MAX_URDF_BYTES}")
        return path.read_bytes()
    except OSError as exc:
        raise UrdfError(path, None, f"cannot be read: {exc.strerror or exc}") from exc


def _parse_xml(path: Path, data: bytes) -> etree._Element:
    parser = etree.XMLParser(
        resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False
    )
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        line = f"line {exc.lineno}" if exc.lineno else None
        raise UrdfError(path, line, f"not well-formed XML: {exc.msg}") from exc
    except ValueError as exc:  # e.g. a str with an encoding declaration
        raise UrdfError(path, None, f"not readable as XML: {exc}") from exc
    dtd = root.getroottree().docinfo.internalDTD
    if dtd is not None and any(True for _ in dtd.iterentities()):
        raise UrdfError(path, "DOCTYPE", "XML entity declarations are not accepted in a URDF")
    if not isinstance(root.tag, str) or root.tag != "robot":
        raise UrdfError(path, None, f"root element is <{root.tag}>, expected <robot>")
    return root


def _element_name(el: etree._Element) -> str:
    name = el.get("name")
    line = f" (line {el.sourceline})" if el.sourceline else ""
    return (
        f"{el.tag} {quote(name)}{line}" if name is not None else f"<{el.tag}> without a name{line}"
    )


def _yourdfpy_load(data: bytes, resolver: MeshResolver):
    import yourdfpy

    with np.errstate(all="ignore"):  # a non-finite origin is reported by _physics
        return yourdfpy.URDF.load(
            io.BytesIO(data),
            build_scene_graph=False,
            load_meshes=False,
            filename_handler=resolver,
        )


def _locate_failure(path: Path, root: etree._Element, resolver: MeshResolver, exc: Exception):
    """yourdfpy could not read the whole file: read each element alone to name the culprit."""
    for el in root:
        if not isinstance(el.tag, str) or el.tag not in ("link", "joint", "material"):
            continue
        single = etree.Element("robot", name=root.get("name"))
        single.append(_copy(el))
        try:
            _yourdfpy_load(etree.tostring(single), resolver)
        except Exception as inner:  # yourdfpy raises KeyError, AttributeError, ValueError...
            raise UrdfError(
                path, _element_name(el), f"cannot be read: {_describe(inner)}"
            ) from inner
    raise UrdfError(path, None, f"yourdfpy cannot read it: {_describe(exc)}") from exc


def _copy(el: etree._Element) -> etree._Element:
    return etree.fromstring(etree.tostring(el))


def _describe(exc: Exception) -> str:
    if isinstance(exc, KeyError):
        return f"missing attribute {exc}"
    if isinstance(exc, AttributeError) and "NoneType" in str(exc):
        return "a required child element is missing"
    return f"{type(exc).__name__}: {exc}"


def _errors(urdf) -> list[str]:
    """yourdfpy's validation report, without the complaints about what the URDF specification
    makes optional (a joint limit's ``lower`` and ``upper`` default to 0)."""
    urdf.validate()
    return [
        e.msg
        for e in urdf.errors
        if "missing attribute 'upper'" not in e.msg and "missing attribute 'lower'" not in e.msg
    ]


def _validation(path: Path, urdf, root: etree._Element) -> None:
    """yourdfpy's validator, run on each element alone so that its report names the element."""
    if not _errors(urdf):
        return
    import yourdfpy

    elements = {(el.tag, el.get("name")): el for el in root if isinstance(el.tag, str)}
    parts = [("link", {"links": [x]}, x.name) for x in urdf.robot.links]
    parts += [("joint", {"joints": [x]}, x.name) for x in urdf.robot.joints]
    for tag, content, name in parts:
        one = yourdfpy.URDF(
            robot=yourdfpy.Robot(name="check", **content),
            build_scene_graph=False,
            load_meshes=False,
        )
        if found := _errors(one):
            el = elements.get((tag, name))
            where = _element_name(el) if el is not None else f"{tag} {quote(name)}"
            raise UrdfError(path, where, "; ".join(found))
    raise UrdfError(path, "robot", "; ".join(_errors(urdf)))


def _structure(path: Path, robot) -> list[str]:
    """Names unique, joints refer to existing links, one parent per link, one root.
    Returns the links ordered parent before child."""
    links = [link.name for link in robot.links]
    if not links:
        raise UrdfError(path, "robot", "the robot has no <link> element")
    seen: set[str] = set()
    for name in links:
        if name in seen:
            raise UrdfError(path, f"link {quote(name)}", "the name is used by two links")
        seen.add(name)
    parent_of: dict[str, str] = {}
    joint_names: set[str] = set()
    for j in robot.joints:
        where = f"joint {quote(j.name)}"
        if j.name in joint_names:
            raise UrdfError(path, where, "the name is used by two joints")
        joint_names.add(j.name)
        for role, link in (("parent", j.parent), ("child", j.child)):
            if link not in seen:
                raise UrdfError(
                    path, where, f"its {role} link {quote(link)} is not a <link> of the robot"
                )
        if j.child in parent_of:
            raise UrdfError(
                path,
                where,
                f"link {quote(j.child)} already has a parent joint ({quote(parent_of[j.child])})",
            )
        parent_of[j.child] = j.name
    roots = [n for n in links if n not in parent_of]
    if len(roots) != 1:
        raise UrdfError(
            path,
            "robot",
            f"expected one root link (a link that is no joint's child), found {len(roots)}"
            + (
                ": " + ", ".join(quote(r) for r in roots[:5])
                if roots
                else " (the joints form a loop)"
            ),
        )
    return links


def _finite(values) -> bool:
    return values is not None and bool(np.all(np.isfinite(np.asarray(values, dtype=float))))


def _not_psd(eig) -> str:
    moments = " ".join(f"{e:.6g}" for e in eig)
    return (
        f"the inertia tensor is not positive semi-definite (principal moments {moments} kg m^2; "
        "all must be >= 0)"
    )


def _physics(path: Path, robot, fixed: frozenset[str] = frozenset()) -> list[str]:
    """Masses, inertias, axes, origins and limits (see the module docstring). Returns the links
    whose principal moments break the triangle inequality (a warning: CAD exports often do, e.g.
    example-robot-data's PR2 and Allegro hand, and the dynamics stay well defined)."""
    mass: dict[str, float] = {}
    unphysical: list[str] = []
    for link in robot.links:
        where = f"link {quote(link.name)}"
        inertial = link.inertial
        if inertial is None:
            mass[link.name] = 0.0
            continue
        m = inertial.mass if inertial.mass is not None else 0.0
        if not (math.isfinite(m) and m >= 0.0):
            raise UrdfError(path, where, f"mass {m!r} kg; a mass must be finite and >= 0 kg")
        mass[link.name] = m
        if inertial.origin is not None and not _finite(inertial.origin):
            raise UrdfError(path, where, "the <inertial> origin is not finite")
        if inertial.inertia is None:
            continue
        inertia = np.asarray(inertial.inertia, dtype=float)
        if not _finite(inertia):
            raise UrdfError(path, where, "the inertia tensor has a non-finite entry")
        eig = np.linalg.eigvalsh(inertia)
        # a link alone: only a clearly negative moment (rounding in CAD exports leaves tiny
        # ones, e.g. -3.5e-8 kg m^2 on TIAGo's antenna); the rigid bodies Pinocchio assembles
        # from the links are checked strictly by :func:`check_bodies`. The triangle inequality
        # should hold to 0.1 % when all three moments are positive (a zero one marks an
        # idealised planar or slender body: the paper's base gives only Izz)
        scale = float(np.max(np.abs(eig)))
        if eig[0] < -max(1e-6 * scale, 1e-6):
            raise UrdfError(path, where, _not_psd(eig))
        if eig[0] > 1e-6 * scale and eig[0] + eig[1] < eig[2] * (1.0 - 1e-3):
            unphysical.append(link.name)
    children: dict[str, list[str]] = {}
    for j in robot.joints:
        children.setdefault(j.parent, []).append(j.child)

    def subtree_mass(link: str) -> float:
        stack, total = [link], 0.0
        while stack:
            name = stack.pop()
            total += mass.get(name, 0.0)
            stack.extend(children.get(name, ()))
        return total

    for j in robot.joints:
        where = f"joint {quote(j.name)}"
        if j.origin is not None and not _finite(j.origin):
            raise UrdfError(path, where, "the <origin> (xyz or rpy) is not finite")
        if j.type in ("revolute", "continuous", "prismatic"):
            axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            if axis.shape != (3,) or not _finite(axis) or not np.linalg.norm(axis) > 1e-12:
                raise UrdfError(
                    path,
                    where,
                    f"axis {np.asarray(j.axis).tolist()} must be 3 finite numbers, not all zero",
                )
        if j.limit is not None:
            lim = j.limit
            for key in ("lower", "upper", "effort", "velocity"):
                value = getattr(lim, key)
                if value is not None and math.isnan(value):
                    raise UrdfError(path, where, f"limit {key} is NaN")
            for key in ("effort", "velocity"):
                value = getattr(lim, key)
                if value is not None and value < 0.0:
                    raise UrdfError(path, where, f"limit {key} {value:g} must be >= 0")
            if j.type != "continuous" and lim.lower is not None and lim.upper is not None:
                if lim.lower > lim.upper:
                    raise UrdfError(
                        path, where, f"limit lower {lim.lower:g} is above upper {lim.upper:g}"
                    )
        if j.type in _MOVING and j.name not in fixed:
            total = subtree_mass(j.child)
            if not total > 0.0:
                raise UrdfError(
                    path,
                    where,
                    f"it moves link {quote(j.child)} and the links below with a total mass of "
                    f"{total:g} kg; a moving body needs a mass > 0 kg (its row of the mass matrix "
                    "would be zero)",
                )
    return unphysical


def check_bodies(model, path: str | Path) -> None:
    """The rigid bodies of a Pinocchio model (links merged through fixed joints): mass and
    inertia finite, inertia about the centre of mass positive semi-definite (tolerance 1e-6
    relative, 1e-12 kg m^2 absolute). Raises :class:`UrdfError` naming the joint that carries
    the body."""
    for j in range(1, model.njoints):
        inertia = np.asarray(model.inertias[j].inertia, dtype=float)
        where = f"joint {quote(model.names[j])}"
        if not _finite(inertia) or not math.isfinite(model.inertias[j].mass):
            raise UrdfError(path, where, "the body it carries has a non-finite mass or inertia")
        eig = np.linalg.eigvalsh(inertia)
        scale = max(float(np.max(np.abs(eig))), 1e-300)
        if eig[0] < -max(1e-6 * scale, 1e-12):
            raise UrdfError(path, where, "the body it carries: " + _not_psd(eig))


def _visual_text(
    path: Path, root: etree._Element, resolver: MeshResolver
) -> tuple[str, tuple[tuple[str, str], ...], tuple[str, ...]]:
    """The URDF with visual mesh references resolved (absolute paths) and missing ones removed,
    the missing ones (link, reference), and every file looked for (existing or not)."""
    vroot = _copy(root)
    missing: list[tuple[str, str]] = []
    looked: list[str] = []
    for link in vroot.iter("link"):
        for visual in list(link.findall("visual")):
            mesh = visual.find("geometry/mesh")
            if mesh is None:
                continue
            ref = mesh.get("filename", "")
            where = f"link {quote(link.get('name'))}"
            target = resolver.resolve(ref, where)
            looked.append(str(target))
            if target.is_file():
                mesh.set("filename", str(target))
            else:
                missing.append((str(link.get("name")), ref))
                link.remove(visual)
    return etree.tostring(vroot, encoding="unicode"), tuple(missing), tuple(looked)


# --- the check's outcome, cached on disk ----------------------------------------------------------

#: the kind of cache entry (``<cache folder>/urdf_check/<key>.npz``, :mod:`dlcc_pin.cache`)
CACHE_KIND = "urdf_check"
#: bump when the rules of the check or the layout of its cache entry change (old entries miss)
CHECK_FORMAT = 1


class _BadEntry(ValueError):
    """A cache entry that does not hold what :meth:`_Outcome.to_json` writes (never trusted;
    always caught here)."""


@dataclass(frozen=True)
class _Outcome:
    """What a passed check found, as stored in the cache: :class:`UrdfCheck` without the path
    and text (the caller's), and the warnings it emits as (class name in
    :mod:`dlcc_pin.errors`, message)."""

    name: str
    links: tuple[str, ...]
    joints: tuple[UrdfJoint, ...]
    visual_text: str
    missing_visuals: tuple[tuple[str, str], ...]
    warnings: tuple[tuple[str, str], ...]

    def to_json(self) -> str:
        return json.dumps(
            {
                "name": self.name,
                "links": self.links,
                "joints": [dataclasses.astuple(j) for j in self.joints],
                "visual_text": self.visual_text,
                "missing_visuals": self.missing_visuals,
                "warnings": self.warnings,
            }
        )

    @classmethod
    def from_json(cls, text: str) -> _Outcome:
        """Raises on anything but what :meth:`to_json` writes (a wrong type, an unknown
        warning class): the entry is then not trusted."""
        d = json.loads(text)
        joints = []
        for name, kind, parent, child, axis, *limits in d["joints"]:
            if not all(isinstance(x, str) for x in (name, kind, parent, child)):
                raise _BadEntry(f"joint {name!r}: a name is not a string")
            x, y, z = (_number(a) for a in axis)
            if None in (x, y, z):
                raise _BadEntry(f"joint {name!r}: axis {axis!r}")
            joints.append(UrdfJoint(name, kind, parent, child, (x, y, z), *map(_number, limits)))
        for category, _ in d["warnings"]:
            _warning_class(category)
        return cls(
            name=str(d["name"]),
            links=tuple(str(n) for n in d["links"]),
            joints=tuple(joints),
            visual_text=str(d["visual_text"]),
            missing_visuals=tuple((str(a), str(b)) for a, b in d["missing_visuals"]),
            warnings=tuple((str(c), str(m)) for c, m in d["warnings"]),
        )


def _number(value) -> float | None:
    """A joint's axis entry or limit as a Python float (None stays None)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _BadEntry(f"{value!r} is not a number")
    return float(value)


def _warning_class(name: str) -> type[DlccWarning]:
    cls = getattr(errors, name, None)
    if not (isinstance(cls, type) and issubclass(cls, DlccWarning)):
        raise _BadEntry(f"{name!r} is not a warning class of dlcc_pin.errors")
    return cls


def _outcome_key(
    path: Path,
    data: bytes,
    root: etree._Element,
    resolver: MeshResolver,
    options: tuple,
) -> str | None:
    """The cache key of a check: the URDF text (after xacro expansion), the path it is read
    from, the bytes of every mesh file it looks for, the options, and the versions of dlcc_pin,
    the check, yourdfpy, lxml and numpy. None when the meshes cannot be resolved (the check
    itself then reports it, in its order)."""
    try:
        _, _, looked = _visual_text(path, root, resolver)
    except Exception:  # a refused mesh (MeshOutsideError) or a path the OS rejects
        return None
    from ._version import __version__

    try:  # the installed version, without importing it
        checker = importlib.metadata.version("yourdfpy")
    except importlib.metadata.PackageNotFoundError:
        return None  # not installed: no caching, the check fails as it would without it
    return cache.cache_key(
        CACHE_KIND,
        f"dlcc_pin {__version__}; check {CHECK_FORMAT}; yourdfpy {checker}; "
        f"lxml {etree.__version__}; numpy {np.__version__}",
        str(path),
        str(path.resolve()),
        data,
        repr((resolver.package_dirs, resolver.roots, resolver.allow_outside, options)),
        cache.files_digest(looked),
    )


def _cached_outcome(store: cache.DiskCache, key: str) -> _Outcome | None:
    """The outcome stored under ``key``, or None (absent; or unusable: deleted, never
    trusted)."""
    hit = store.load(CACHE_KIND, key, ("outcome",))
    if hit is None:
        return None
    try:
        return _Outcome.from_json(str(hit["outcome"]))
    except Exception:  # readable npz, unusable record: rewritten by the caller
        store.path(CACHE_KIND, key).unlink(missing_ok=True)
        return None


def _judge(
    path: Path,
    data: bytes,
    root: etree._Element,
    resolver: MeshResolver,
    locked_joints: Sequence[str],
    free_joints: Sequence[str] | None,
) -> _Outcome:
    """The check itself (yourdfpy and the rules of the module docstring); raises
    :class:`UrdfError` naming the element at fault."""
    try:
        urdf = _yourdfpy_load(data, resolver)
    except Exception as exc:  # any parser failure is located below
        _locate_failure(path, root, resolver, exc)
    _validation(path, urdf, root)
    links = _structure(path, urdf.robot)
    still = {
        j.name for j in urdf.robot.joints if free_joints is not None and j.name not in free_joints
    }
    unphysical = _physics(path, urdf.robot, frozenset(locked_joints) | still)
    visual_text, missing, _ = _visual_text(path, root, resolver)
    warned: list[tuple[str, str]] = []
    if missing:
        shown = first_few([f"link {quote(link)}: {quote(ref)}" for link, ref in missing])
        warned.append(
            (
                MissingMeshWarning.__name__,
                f"{path}: {len(missing)} visual mesh file(s) not found ({shown}); the robot "
                "loads without them",
            )
        )
    if unphysical:
        warned.append(
            (
                UrdfWarning.__name__,
                f"{path}: the inertia of {len(unphysical)} link(s) breaks the triangle "
                f"inequality I1 + I2 >= I3 ({first_few([quote(n) for n in unphysical])}): no "
                "rigid body has such moments; check the URDF's <inertia>",
            )
        )
    joints = tuple(
        UrdfJoint(
            name=j.name,
            type=j.type,
            parent=j.parent,
            child=j.child,
            axis=tuple(float(a) for a in (j.axis if j.axis is not None else (1.0, 0.0, 0.0))),
            lower=None if j.limit is None else _number(j.limit.lower),
            upper=None if j.limit is None else _number(j.limit.upper),
            effort=None if j.limit is None else _number(j.limit.effort),
            velocity=None if j.limit is None else _number(j.limit.velocity),
        )
        for j in urdf.robot.joints
    )
    return _Outcome(urdf.robot.name, tuple(links), joints, visual_text, missing, tuple(warned))


def check_urdf(
    path: str | Path,
    text: str | bytes | None = None,
    *,
    package_dirs: Sequence[str | Path] = (),
    allow_outside_meshes: bool = False,
    locked_joints: Sequence[str] = (),
    free_joints: Sequence[str] | None = None,
    warn: bool = True,
) -> UrdfCheck:
    """Read and judge a URDF (see the module docstring); ``text`` replaces the file's content
    (an expanded xacro), ``path`` still locates relative mesh references. Joints named in
    ``locked_joints``, or not in ``free_joints`` when given, need not move any mass (they will
    not move).

    A passed check is stored in the disk cache (:mod:`dlcc_pin.cache`, kind ``urdf_check``)
    under a hash of everything it depends on (:func:`_outcome_key`); a hit gives the same
    result and the same warnings without importing yourdfpy. A failing check is never stored:
    its error is found again each time.

    Raises :class:`UrdfError` naming the element at fault; warns once
    (:class:`MissingMeshWarning`) when visual meshes are missing.
    """
    path = Path(path)
    data = _read(path, text)
    root = _parse_xml(path, data)
    resolver = MeshResolver(path, package_dirs, allow_outside=allow_outside_meshes)
    named = data
    if not root.get("name"):  # urdfdom accepts it (example-robot-data's ur3 has none)
        root.set("name", path.name.split(".")[0] or "robot")
        named = etree.tostring(root)
    options = (
        tuple(sorted(locked_joints)),
        None if free_joints is None else tuple(sorted(free_joints)),
    )
    store = cache.active()
    key = None if store is None else _outcome_key(path, named, root, resolver, options)
    outcome = None if key is None else _cached_outcome(store, key)
    if outcome is None:
        outcome = _judge(path, named, root, resolver, *options)
        if key is not None:
            store.save(CACHE_KIND, key, {"outcome": np.array(outcome.to_json())})
    if warn:
        for category, message in outcome.warnings:
            warnings.warn(message, _warning_class(category), stacklevel=3)
    return UrdfCheck(
        path=path,
        name=outcome.name,
        links=outcome.links,
        joints=outcome.joints,
        text=data.decode("utf-8", errors="replace") if isinstance(data, bytes) else data,
        visual_text=outcome.visual_text,
        missing_visuals=outcome.missing_visuals,
    )


__all__ = [
    "MAX_URDF_BYTES",
    "MeshOutsideError",
    "MeshResolver",
    "MissingMeshWarning",
    "UrdfCheck",
    "UrdfError",
    "UrdfJoint",
    "check_bodies",
    "check_urdf",
]
