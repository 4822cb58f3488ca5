"""The URDF pre-check (dlcc_pin.urdf_check) in front of Pinocchio.

Each broken URDF is a small hand-written two-link arm with one thing changed; the checks must name
the link or joint at fault. Mesh references are resolved inside the URDF's folder and the package
folders it names; a missing visual mesh is one warning and the robot still loads.
"""

from __future__ import annotations

import tempfile
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dlcc_pin.cli import main
from dlcc_pin.errors import MeshOutsideError, MissingMeshWarning, UrdfError, UrdfWarning
from dlcc_pin.robot import inspect_urdf, load_robot
from dlcc_pin.urdf_check import MeshResolver, check_urdf

ROBOTS = Path(__file__).resolve().parents[1] / "robots"

STL = """solid t
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 0.1 0 0
vertex 0 0.1 0
endloop
endfacet
endsolid t
"""

INERTIA = '<inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/>'


def arm_urdf(
    *,
    mass2: str = "2.0",
    inertia2: str = INERTIA,
    axis2: str = "0 0 1",
    origin2: str = "0.5 0 0",
    visual1: str = "",
    visual2: str = "",
    extra: str = "",
) -> str:
    """A base link, two revolute joints about z, masses 3 kg and ``mass2``."""
    return f"""<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="0.25 0 0"/><mass value="3.0"/>{INERTIA}</inertial>
    {visual1}
  </link>
  <link name="link2">
    <inertial><origin xyz="0.25 0 0"/><mass value="{mass2}"/>{inertia2}</inertial>
    {visual2}
  </link>
  <link name="ee"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="{origin2}"/><axis xyz="{axis2}"/>
    <limit lower="-3" upper="3" effort="30" velocity="5"/>
  </joint>
  <joint name="tool" type="fixed"><parent link="link2"/><child link="ee"/>
    <origin xyz="0.5 0 0"/></joint>
  {extra}
</robot>
"""


def mesh_visual(ref: str) -> str:
    return f'<visual><geometry><mesh filename="{ref}"/></geometry></visual>'


def write(folder: Path, text: str, name: str = "arm.urdf") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(text)
    return path


def test_a_good_arm_loads_and_matches_pinocchio_read_from_the_file(tmp_path):
    """The model built from the checked text equals the one Pinocchio reads from the file."""
    path = write(tmp_path, arm_urdf())
    robot = load_robot(path, base="fixed", visuals=False)
    ref = pin.buildModelFromUrdf(str(path))
    assert robot.model.names.tolist() == ref.names.tolist()
    for a, b in zip(robot.model.inertias, ref.inertias, strict=True):
        assert np.allclose(a.toDynamicParameters(), b.toDynamicParameters(), atol=1e-15)
    check = check_urdf(path)
    assert check.links == ("base", "link1", "link2", "ee")
    assert [(j.name, j.type, j.parent, j.child) for j in check.joints][:2] == [
        ("j1", "revolute", "base", "link1"),
        ("j2", "revolute", "link1", "link2"),
    ]
    assert check.joints[1].effort == 30.0 and check.joints[1].upper == 3.0


@pytest.mark.parametrize(
    ("change", "element", "words"),
    [
        ({"mass2": "-1"}, "link 'link2'", ["mass", "-1"]),
        ({"mass2": "inf"}, "link 'link2'", ["mass", "inf"]),
        ({"mass2": "nan"}, "link 'link2'", ["mass", "nan"]),
        (
            {"inertia2": INERTIA.replace('ixx="0.02"', 'ixx="-1"')},
            "link 'link2'",
            ["positive semi-definite"],
        ),
        ({"inertia2": INERTIA.replace('izz="0.02"', 'izz="nan"')}, "link 'link2'", ["finite"]),
        ({"axis2": "nan 0 1"}, "joint 'j2'", ["axis"]),
        ({"axis2": "0 0 0"}, "joint 'j2'", ["axis", "not all zero"]),
        ({"origin2": "inf 0 0"}, "joint 'j2'", ["origin", "finite"]),
        ({"mass2": "0", "inertia2": INERTIA.replace("0.02", "0")}, "joint 'j2'", ["mass > 0"]),
        ({"axis2": "0 0 x"}, "joint 'j2'", ["cannot be read"]),
        ({"mass2": "heavy"}, "link 'link2'", ["cannot be read"]),
        (
            {"extra": '<joint name="j3" type="revolute"><parent link="ee"/></joint>'},
            "joint 'j3'",
            [],
        ),
        (
            {
                "extra": '<joint name="j4" type="fixed"><parent link="ee"/>'
                '<child link="nope"/></joint>'
            },
            "joint 'j4'",
            ["'nope'", "not a <link>"],
        ),
        (
            {
                "extra": '<joint name="j5" type="fixed"><parent link="base"/>'
                '<child link="link2"/></joint>'
            },
            "joint 'j5'",
            ["already has a parent"],
        ),
        (
            {
                "extra": '<joint name="j6" type="revolute"><parent link="link2"/><child link="x"/>'
                '<limit effort="1" velocity="nan"/></joint><link name="x"/>'
            },
            "joint 'j6'",
            ["NaN"],
        ),
    ],
)
def test_a_broken_element_is_named(tmp_path, change, element, words):
    path = write(tmp_path, arm_urdf(**change))
    with pytest.raises(UrdfError) as info:
        load_robot(path, base="fixed", visuals=False)
    message = str(info.value)
    assert str(path) in message and element in message, message
    for word in words:
        assert word in message, message


def test_a_point_mass_on_the_axis_is_a_singular_mass_matrix_naming_the_joint(tmp_path):
    """link2's mass sits on j2's axis with no inertia: j2 moves mass but no inertia about its
    axis, so M(q) is singular (Pinocchio: its diagonal entry is 0)."""
    text = arm_urdf(inertia2=INERTIA.replace("0.02", "0")).replace(
        '<origin xyz="0.25 0 0"/><mass value="2.0"/>', '<origin xyz="0 0 0"/><mass value="2.0"/>'
    )
    path = write(tmp_path, text.replace('<origin xyz="0.5 0 0"/></joint>', "</joint>"))
    with pytest.raises(UrdfError, match=r"joint 'j2'.*mass matrix is singular"):
        load_robot(path, base="fixed", visuals=False)


def test_not_well_formed_xml_gives_the_line(tmp_path):
    path = write(tmp_path, arm_urdf().replace('</link>\n  <link name="ee"/>', '<link name="ee"/>'))
    with pytest.raises(UrdfError, match=r"line \d+: not well-formed XML"):
        check_urdf(path)


def test_an_entity_declaration_is_refused(tmp_path):
    """An XML entity could pull any file of the machine into the model's strings."""
    text = arm_urdf().replace(
        '<?xml version="1.0"?>',
        '<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY x SYSTEM "/etc/passwd">]>',
    )
    with pytest.raises(UrdfError, match="entity"):
        check_urdf(write(tmp_path, text))


def test_a_link_breaking_the_triangle_inequality_is_one_warning(tmp_path):
    bad = INERTIA.replace('izz="0.02"', 'izz="0.1"')
    path = write(tmp_path, arm_urdf(inertia2=bad))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_robot(path, base="fixed", visuals=False)
    msgs = [str(w.message) for w in caught if issubclass(w.category, UrdfWarning)]
    assert len(msgs) == 1 and "link2" in msgs[0] and "triangle" in msgs[0]


# --- meshes: confinement and missing files ------------------------------------------------------


@pytest.fixture()
def tree(tmp_path):
    """tmp/secret.stl outside; tmp/pkgs/arm_pkg/{package.xml, urdf/, meshes/a.stl}."""
    (tmp_path / "secret.stl").write_text(STL)
    pkg = tmp_path / "pkgs" / "arm_pkg"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "meshes" / "a.stl").write_text(STL)
    (pkg / "urdf").mkdir()
    (pkg / "urdf" / "here.stl").write_text(STL)
    (pkg / "package.xml").write_text("<package><name>arm_pkg</name></package>")
    return tmp_path


@pytest.mark.parametrize(
    "ref",
    [
        "../../../secret.stl",
        "package://../../secret.stl",
        "package://arm_pkg/../../secret.stl",
        "{tmp}/secret.stl",
        "file://{tmp}/secret.stl",
        "http://example.com/a.stl",
    ],
)
def test_a_mesh_outside_the_robot_folders_is_refused(tree, ref):
    ref = ref.format(tmp=tree)
    path = write(tree / "pkgs" / "arm_pkg" / "urdf", arm_urdf(visual1=mesh_visual(ref)))
    with pytest.raises(MeshOutsideError) as info:
        load_robot(path, base="fixed", package_dirs=[tree / "pkgs"])
    assert "link 'link1'" in str(info.value) and "allow_outside_meshes" in str(info.value)
    if "http" not in ref and "package://.." not in ref:  # the explicit option lifts it
        robot = load_robot(
            path, base="fixed", package_dirs=[tree / "pkgs"], allow_outside_meshes=True
        )
        assert [Path(g.meshPath).name for g in robot.visual_model.geometryObjects] == ["secret.stl"]


@pytest.mark.parametrize(
    "ref",
    ["here.stl", "../meshes/a.stl", "package://arm_pkg/meshes/a.stl", "{pkg}/meshes/a.stl"],
)
def test_meshes_inside_the_urdf_folder_or_its_packages_resolve(tree, ref):
    pkg = tree / "pkgs" / "arm_pkg"
    path = write(pkg / "urdf", arm_urdf(visual1=mesh_visual(ref.format(pkg=pkg))))
    robot = load_robot(path, base="fixed", package_dirs=[tree / "pkgs"])
    (geom,) = robot.visual_model.geometryObjects
    assert Path(geom.meshPath).resolve().parent in (pkg / "meshes", pkg / "urdf")


def test_package_urls_resolve_without_package_dirs_through_the_folder_name(tree):
    """ROS convention: ``package://arm_pkg/`` is the folder called arm_pkg above the URDF."""
    path = write(tree / "pkgs" / "arm_pkg" / "urdf", arm_urdf())
    resolver = MeshResolver(path)
    assert (
        resolver.resolve("package://arm_pkg/meshes/a.stl")
        == (tree / "pkgs" / "arm_pkg" / "meshes" / "a.stl").resolve()
    )


def test_a_missing_visual_mesh_is_one_warning_and_the_robot_loads(tree, capsys):
    pkg = tree / "pkgs" / "arm_pkg"
    text = arm_urdf(
        visual1=mesh_visual("../meshes/gone.stl"), visual2=mesh_visual("../meshes/a.stl")
    ).replace(
        "</robot>",
        '<link name="l3">' + mesh_visual("gone2.dae") + "</link>"
        '<joint name="j3" type="fixed"><parent link="ee"/><child link="l3"/></joint></robot>',
    )
    path = write(pkg / "urdf", text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = load_robot(path, base="fixed")
    missing = [w for w in caught if issubclass(w.category, MissingMeshWarning)]
    assert len(missing) == 1
    assert "2 visual mesh file(s) not found" in str(missing[0].message)
    assert "'link1'" in str(missing[0].message) and "'l3'" in str(missing[0].message)
    assert [Path(g.meshPath).name for g in robot.visual_model.geometryObjects] == ["a.stl"]
    assert robot.missing_visuals == (("link1", "../meshes/gone.stl"), ("l3", "gone2.dae"))
    assert robot.with_payload(1.0).missing_visuals == robot.missing_visuals
    # and `dlcc info` works, with one warning line, listing joints and frames without --ee-frame
    assert main(["info", str(path), "--base", "fixed"]) == 0
    out, err = capsys.readouterr()
    assert err.count("warning:") == 1 and "Traceback" not in err
    assert "'j2' revolute: 'link1' -> 'link2'" in out
    assert "frames (9): base, j1, link1, j2, link2, tool, ee, j3, l3" in out
    assert "end-effector frame: ee" in out


def test_dlcc_info_needs_no_frame(capsys):
    """issue 10: `dlcc info URDF` lists joints and frames when the URDF has no frame `ee`."""
    assert main(["info", "panda", "--base", "fixed"]) == 0
    out, err = capsys.readouterr()
    assert "none given" in out and "'panda_joint7' revolute" in out
    assert "panda_hand_tcp" in out.splitlines()[-1] and err == ""


def test_a_collision_mesh_is_never_looked_up(tree):
    """Collision geometry is not loaded: a missing or outside collision mesh is no concern."""
    col = '<collision><geometry><mesh filename="/nowhere/x.stl"/></geometry></collision>'
    path = write(tree / "r", arm_urdf(visual1=col))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_robot(path, base="fixed")


def test_example_robot_data_meshes_resolve_in_its_share_folder():
    check = inspect_urdf("panda", warn=False)
    assert not check.missing_visuals
    import xml.etree.ElementTree as ET

    refs = [m.get("filename") for m in ET.fromstring(check.visual_text).iter("mesh")]
    visual = [r for r in refs if not r.startswith("package://")]  # collisions stay as written
    assert len(visual) == 11 and all(Path(r).is_absolute() and Path(r).is_file() for r in visual)


def test_a_xacro_leaves_nothing_in_the_temp_folder(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    robot = load_robot(ROBOTS / "puma_linear_track.urdf.xacro", base="fixed", visuals=False)
    assert robot.n == 4
    assert list(tmp_path.iterdir()) == []


def test_the_scenario_key_allows_outside_meshes(tree):
    """``[robot] allow_outside_meshes = true`` reaches load_robot; false is the default and is
    left out of the table (the content hash of existing scenarios is unchanged)."""
    from dlcc_pin.spec import RobotSpec, TableReader

    path = write(tree / "r", arm_urdf(visual1=mesh_visual("../secret.stl")))
    table = {"urdf": str(path), "base": "fixed"}
    spec = RobotSpec.from_table(TableReader(table, "robot", None))
    assert "allow_outside_meshes" not in spec.to_table()
    with pytest.raises(MeshOutsideError, match=r"allow_outside_meshes = true in \[robot\]"):
        spec.load()
    table["allow_outside_meshes"] = True
    spec = RobotSpec.from_table(TableReader(table, "robot", None))
    assert spec.to_table()["allow_outside_meshes"] is True
    assert [Path(g.meshPath).name for g in spec.load().visual_model.geometryObjects] == [
        "secret.stl"
    ]
