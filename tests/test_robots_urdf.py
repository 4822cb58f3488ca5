"""The robot files in robots/: they load in Pinocchio and carry the paper's tables exactly.

Tolerances: table values 1e-12 (absolute; they are decimal literals, so only parsing and one
frame change round them). Run ``python tests/test_robots_urdf.py regenerate`` to rebuild the
generated .urdf files from their .urdf.xacro sources.
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
PLANAR = ROBOTS / "planar_mobile_manipulator.urdf"
PLANAR_JOINT = ROBOTS / "planar_mobile_manipulator_joint_inertia.urdf"
PUMA = ROBOTS / "puma_linear_track.urdf"
TOL = 1e-12

#: generated file -> (xacro source, xacro arguments)
GENERATED = {
    PLANAR: (ROBOTS / "planar_mobile_manipulator.urdf.xacro", {"inertia_reading": "centroidal"}),
    PLANAR_JOINT: (ROBOTS / "planar_mobile_manipulator.urdf.xacro", {"inertia_reading": "joint"}),
    PUMA: (ROBOTS / "puma_linear_track.urdf.xacro", {}),
}

# paper Table 1 and the planar motor data [m, kg, kg m^2, N m, rad/s]
L0, B, R_WHEEL = 0.4, 0.171, 0.075
M_BASE, IZZ_BASE, M_WHEEL, I_WHEEL = 94.0, 6.609, 5.0, (0.131, 0.01, 0.131)
L1, L2, LC1, LC2, M1, M2, I1, I2 = 0.5, 0.5, 0.25, 0.25, 5.0, 3.0, 0.416, 0.0625
PLANAR_EFFORT, PLANAR_VELOCITY = (34.67, 12.21), (5.37, 5.09)
# paper Table 2 and the Puma motor data
PUMA_MASSES = (12.0, 10.0, 5.0)
PUMA_COMS = ((0.0, -0.2, 0.0), (-0.25, 0.0, 0.0), (-0.25, 0.0, 0.0))
PUMA_INERTIAS = ((0.2, 0.2, 0.0), (0.0, 0.2, 0.2), (0.0, 0.1, 0.1))
PUMA_EFFORT, PUMA_VELOCITY = (10.0, 30.0, 6.67), (5.71, 6.41, 4.6)
PUMA_DH_OFFSETS = ((np.pi / 2, 0.0, 0.4), (0.0, 0.5, 0.0), (0.0, 0.5, 0.0))  # alpha, a, d


def expand_xacro(source: Path, subargs: dict[str, str]) -> str:
    """The URDF text that xacrodoc generates from ``source`` with ``subargs``."""
    from xacrodoc import XacroDoc

    return XacroDoc.from_file(str(source), subargs=dict(subargs)).to_urdf_string()


def regenerate() -> None:
    """Write every generated .urdf from its .urdf.xacro source."""
    for target, (source, subargs) in GENERATED.items():
        target.write_text(expand_xacro(source, subargs))
        print(f"wrote {target} from {source.name} {subargs}")


def planar_model(path: Path = PLANAR) -> pin.Model:
    return pin.buildModelFromUrdf(str(path), pin.JointModelPlanar())


def inertial(path: Path, link: str) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass [kg], com [m], inertia (3, 3) [kg m^2]) of a link's <inertial>, from the XML."""
    el = ET.parse(path).getroot().find(f"link[@name='{link}']/inertial")
    assert el is not None, f"{path.name}: link {link} has no <inertial>"
    mass = float(el.find("mass").get("value"))
    origin = el.find("origin")
    assert origin.get("rpy", "0 0 0").split() == ["0", "0", "0"]
    com = np.array([float(v) for v in origin.get("xyz").split()])
    a = {k: float(v) for k, v in el.find("inertia").attrib.items()}
    inertia = np.array(
        [
            [a["ixx"], a["ixy"], a["ixz"]],
            [a["ixy"], a["iyy"], a["iyz"]],
            [a["ixz"], a["iyz"], a["izz"]],
        ]
    )
    return mass, com, inertia


def assert_inertia(found: pin.Inertia, mass: float, com, inertia, what: str) -> None:
    """Compare a Pinocchio inertia with (mass [kg], com [m], centroidal inertia [kg m^2])."""
    np.testing.assert_allclose(found.mass, mass, atol=TOL, rtol=0, err_msg=f"{what}: mass")
    np.testing.assert_allclose(found.lever, com, atol=TOL, rtol=0, err_msg=f"{what}: com")
    np.testing.assert_allclose(found.inertia, inertia, atol=TOL, rtol=0, err_msg=f"{what}: inertia")


# --- generated files ------------------------------------------------------------------------


@pytest.mark.parametrize("target", list(GENERATED), ids=lambda p: p.name)
def test_generated_urdf_is_up_to_date(target: Path):
    """Each .urdf equals the xacrodoc expansion of its .urdf.xacro.

    Compared as canonical XML (C14N without comments, whitespace-only text stripped), so a
    different pretty-printer in another xacrodoc version does not matter; any change of an
    element, attribute or value does.
    """
    source, subargs = GENERATED[target]

    def canonical(text: str) -> str:
        return ET.canonicalize(xml_data=text, strip_text=True)

    assert canonical(target.read_text()) == canonical(expand_xacro(source, subargs)), (
        f"{target.name} is out of date with {source.name}; run "
        f"`python tests/test_robots_urdf.py regenerate`"
    )


def test_planar_xacro_rejects_unknown_inertia_reading():
    """A typo in the xacro argument fails loudly instead of producing a robot."""
    with pytest.raises(Exception, match="inertia_reading must be centroidal or joint"):
        expand_xacro(GENERATED[PLANAR][0], {"inertia_reading": "about_joint"})


# --- planar mobile manipulator ----------------------------------------------------------------


def test_planar_loads_with_planar_root():
    """nq = 6, nv = 5: planar base (x, y, cos, sin) + joint1 + joint2; wheels are fixed."""
    model = planar_model()
    assert (model.nq, model.nv) == (6, 5)
    assert list(model.names) == ["universe", "root_joint", "joint1", "joint2"]
    for frame in ("base_link", "wheel_left", "wheel_right", "link1", "link2", "ee"):
        assert model.existFrame(frame), frame


def test_planar_urdf_inertials_equal_table_1():
    """The <inertial> blocks are Table 1 (base Ixx = Iyy = 0 as tabled, links thin rods)."""
    m, c, inertia = inertial(PLANAR, "base_link")
    assert m == M_BASE
    np.testing.assert_allclose(c, [0.0, 0.0, 0.0], atol=TOL)  # choice: base CoM at F
    np.testing.assert_allclose(inertia, np.diag([0.0, 0.0, IZZ_BASE]), atol=TOL)
    for side in ("left", "right"):
        m, c, inertia = inertial(PLANAR, f"wheel_{side}")
        assert m == M_WHEEL
        np.testing.assert_allclose(c, 0.0, atol=TOL)
        np.testing.assert_allclose(inertia, np.diag(I_WHEEL), atol=TOL)
    for link, mass, lc, izz in (("link1", M1, LC1, I1), ("link2", M2, LC2, I2)):
        m, c, inertia = inertial(PLANAR, link)
        assert m == mass
        np.testing.assert_allclose(c, [lc, 0.0, 0.0], atol=TOL)
        np.testing.assert_allclose(inertia, np.diag([0.0, izz, izz]), atol=TOL)


def test_planar_model_inertias_equal_table_1():
    """Pinocchio's bodies: links as tabled; base_link = base + both wheels merged.

    The merged base is recomputed here by hand with the parallel-axis theorem.
    """
    model = planar_model()
    j1, j2 = model.getJointId("joint1"), model.getJointId("joint2")
    assert_inertia(model.inertias[j1], M1, [LC1, 0, 0], np.diag([0, I1, I1]), "link1")
    assert_inertia(model.inertias[j2], M2, [LC2, 0, 0], np.diag([0, I2, I2]), "link2")

    z_w = -0.30 + R_WHEEL  # wheel centre height below F [m] (visual floor at -0.30 m)
    parts = [(M_BASE, np.zeros(3), np.diag([0, 0, IZZ_BASE]))]
    parts += [(M_WHEEL, np.array([-L0, y, z_w]), np.diag(I_WHEEL)) for y in (B, -B)]
    mass = sum(m for m, _, _ in parts)
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = sum(
        I + m * (np.dot(c - com, c - com) * np.eye(3) - np.outer(c - com, c - com))
        for m, c, I in parts
    )
    base = model.inertias[model.getJointId("root_joint")]
    assert_inertia(base, mass, com, inertia, "base_link (merged)")
    np.testing.assert_allclose(mass, 104.0, atol=TOL)


def test_planar_wheel_and_ee_placements():
    """Wheels at G = (-L0, 0) +- b y and at the floor minus r; ee at x = L2 on link2."""
    model = planar_model()
    for name, y in (("wheel_left", B), ("wheel_right", -B)):
        frame = model.frames[model.getFrameId(name)]
        np.testing.assert_allclose(frame.placement.translation, [-L0, y, -0.30 + R_WHEEL], atol=TOL)
        np.testing.assert_allclose(frame.placement.rotation, np.eye(3), atol=TOL)
    ee = model.frames[model.getFrameId("ee")]
    assert model.names[ee.parentJoint] == "joint2"
    np.testing.assert_allclose(ee.placement.translation, [L2, 0, 0], atol=TOL)
    np.testing.assert_allclose(
        model.jointPlacements[model.getJointId("joint2")].translation, [L1, 0, 0], atol=TOL
    )
    np.testing.assert_allclose(
        model.jointPlacements[model.getJointId("joint1")].translation, [0, 0, 0], atol=TOL
    )


def test_planar_limits_carry_motor_data():
    """effort = stall torque [N m], velocity = no-load speed [rad/s]; position boxes."""
    model = planar_model()
    idx_v = [model.joints[model.getJointId(n)].idx_v for n in ("joint1", "joint2")]
    idx_q = [model.joints[model.getJointId(n)].idx_q for n in ("joint1", "joint2")]
    np.testing.assert_allclose(model.effortLimit[idx_v], PLANAR_EFFORT, atol=TOL)
    np.testing.assert_allclose(model.velocityLimit[idx_v], PLANAR_VELOCITY, atol=TOL)
    np.testing.assert_allclose(model.lowerPositionLimit[idx_q], [-3 * np.pi, -np.pi], atol=TOL)
    np.testing.assert_allclose(model.upperPositionLimit[idx_q], [3 * np.pi, np.pi], atol=TOL)


def _xml_leaves(path: Path) -> dict[str, str]:
    """Every attribute of the URDF as {"/robot/link[link1]/inertial/inertia@izz": value}.

    Unnamed siblings with the same tag get an index (``visual.1``) to keep keys unique.
    """
    out: dict[str, str] = {}

    def walk(el: ET.Element, key: str) -> None:
        for attr, value in el.attrib.items():
            out[f"{key}@{attr}"] = value
        seen: dict[str, int] = {}
        for child in el:
            tag = child.tag if isinstance(child.tag, str) else "comment"
            n = seen[tag] = seen.get(tag, -1) + 1
            name = f"[{child.get('name')}]" if child.get("name") else (f".{n}" if n else "")
            walk(child, f"{key}/{tag}{name}")

    walk(ET.parse(path).getroot(), "/robot")
    return out


def test_joint_inertia_variant_differs_only_in_link1_inertia():
    """The joint-reading file differs only in link1's Iyy = Izz = I1 - m1 Lc1^2 = 0.1035."""
    a, b = _xml_leaves(PLANAR), _xml_leaves(PLANAR_JOINT)
    assert a.keys() == b.keys()
    differing = sorted(k for k in a if a[k] != b[k])
    assert len(differing) == 2, differing
    assert differing == [
        "/robot/link[link1]/inertial/inertia@iyy",
        "/robot/link[link1]/inertial/inertia@izz",
    ], differing
    _, _, inertia = inertial(PLANAR_JOINT, "link1")
    i1c = I1 - M1 * LC1**2
    np.testing.assert_allclose(i1c, 0.1035, atol=TOL)
    np.testing.assert_allclose(inertia, np.diag([0.0, i1c, i1c]), atol=TOL)

    m_a, m_b = planar_model(PLANAR), planar_model(PLANAR_JOINT)
    for j in range(1, m_a.njoints):
        same = np.allclose(
            m_a.inertias[j].toDynamicParameters(),
            m_b.inertias[j].toDynamicParameters(),
            atol=TOL,
            rtol=0,
        )
        assert same == (m_a.names[j] != "joint1"), m_a.names[j]


# --- Puma on a linear track -------------------------------------------------------------------


def puma_model() -> pin.Model:
    return pin.buildModelFromUrdf(str(PUMA))


def test_puma_loads():
    """nq = nv = 4: track + three revolute joints; DH link frames and ee exist."""
    model = puma_model()
    assert (model.nq, model.nv) == (4, 4)
    assert list(model.names) == ["universe", "track", "joint1", "joint2", "joint3"]
    for frame in ("world", "carriage", "link1", "link2", "link3", "ee"):
        assert model.existFrame(frame), frame
    assert isinstance(model.joints[1].extract(), pin.JointModelPX)


def test_puma_urdf_inertials_equal_table_2():
    """linkI's <inertial> is Table 2's row I verbatim (DH frame I, centroidal)."""
    for i in range(3):
        m, c, inertia = inertial(PUMA, f"link{i + 1}")
        assert m == PUMA_MASSES[i]
        np.testing.assert_allclose(c, PUMA_COMS[i], atol=TOL)
        np.testing.assert_allclose(inertia, np.diag(PUMA_INERTIAS[i]), atol=TOL)
    m, c, inertia = inertial(PUMA, "carriage")
    assert m == 21.0
    # choice: solid box 0.4 x 0.3 x 0.1 m hanging below DH frame 0
    box = np.array([0.4, 0.3, 0.1])
    np.testing.assert_allclose(c, [0, 0, -0.05], atol=TOL)
    expected = (
        21.0
        / 12
        * np.diag([box[1] ** 2 + box[2] ** 2, box[0] ** 2 + box[2] ** 2, box[0] ** 2 + box[1] ** 2])
    )
    np.testing.assert_allclose(inertia, expected, atol=TOL)


def test_puma_model_inertias_equal_table_2():
    """Joint bodies = Table 2 rows moved by the fixed DH offset Tz(d) Tx(a) Rx(alpha).

    The offset is applied here by hand: com -> p + R c, inertia -> R I R'.
    """
    model = puma_model()
    for i, (alpha, a, d) in enumerate(PUMA_DH_OFFSETS):
        ca, sa = np.cos(alpha), np.sin(alpha)
        R = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
        p = np.array([a, 0, d])
        body = model.inertias[model.getJointId(f"joint{i + 1}")]
        assert_inertia(
            body,
            PUMA_MASSES[i],
            p + R @ np.asarray(PUMA_COMS[i]),
            R @ np.diag(PUMA_INERTIAS[i]) @ R.T,
            f"joint{i + 1} body",
        )
    # the fixed offsets end up in the next joint's placement (fixed joints are merged)
    placements = [model.jointPlacements[model.getJointId(f"joint{i}")] for i in (1, 2, 3)]
    np.testing.assert_allclose(placements[0].homogeneous, np.eye(4), atol=TOL)
    for placement, (alpha, a, d) in zip(placements[1:], PUMA_DH_OFFSETS[:2], strict=True):
        np.testing.assert_allclose(placement.translation, [a, 0, d], atol=TOL)
        np.testing.assert_allclose(placement.rotation, pin.utils.rotate("x", alpha), atol=TOL)


def test_puma_limits_carry_motor_data():
    """Joints: stall torque [N m], no-load speed [rad/s]; track: chosen 1000 N, 2 m/s."""
    model = puma_model()
    np.testing.assert_allclose(model.effortLimit, (1000.0, *PUMA_EFFORT), atol=TOL)
    np.testing.assert_allclose(model.velocityLimit, (2.0, *PUMA_VELOCITY), atol=TOL)
    np.testing.assert_allclose(model.lowerPositionLimit, [-1.0, -np.pi, -np.pi, -np.pi], atol=TOL)
    np.testing.assert_allclose(model.upperPositionLimit, [1.0, np.pi, np.pi, np.pi], atol=TOL)


if __name__ == "__main__":
    if sys.argv[1:] == ["regenerate"]:
        regenerate()
    else:
        sys.exit(f"usage: {sys.argv[0]} regenerate")
