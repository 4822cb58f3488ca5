"""Inputs for the replay tests: a one-link robot whose names carry markup, and a made-up run.

The URDF's link, joint and frame names hold ``</script>``, ``<b>``, quotes, ``&`` and an
``<img onerror=...>`` that would set ``window.pwned`` if it were ever parsed as HTML. The run
turns the joint from 0 to 1 rad in 1 s (31 samples), with the end effector on the 0.5 m circle.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

LINK = "arm</script><b>\"'&"
JOINT = 'j</script><img src=x onerror="window.pwned=1">'
TIP = 'tip<img src=x onerror="window.pwned=1">'
MARKUP = ("</script>", "<b>", "<img", "onerror")


def _xml(name: str) -> str:
    return (
        name.replace("&", "&amp;")
        .replace("<", "&lt;")
        .replace(">", "&gt;")
        .replace('"', "&quot;")
        .replace("'", "&apos;")
    )


def hostile_urdf(folder: Path, mesh: str | None = None) -> Path:
    """Write the one-link robot (a box, or ``mesh`` as its visual) into ``folder``."""
    shape = f'<mesh filename="{mesh}"/>' if mesh else '<box size="0.5 0.05 0.05"/>'
    link, joint, tip = _xml(LINK), _xml(JOINT), _xml(TIP)
    text = f"""<?xml version="1.0"?>
<robot name="evil&lt;/script&gt;">
  <link name="base"/>
  <link name="{link}">
    <inertial><mass value="1"/><origin xyz="0.25 0 0"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.25 0 0"/><geometry>{shape}</geometry></visual>
  </link>
  <joint name="{joint}" type="revolute">
    <parent link="base"/><child link="{link}"/>
    <axis xyz="0 0 1"/><limit effort="10" velocity="5" lower="-3" upper="3"/>
  </joint>
  <link name="{tip}"/>
  <joint name="ee_joint" type="fixed">
    <parent link="{link}"/><child link="{tip}"/><origin xyz="0.5 0 0"/>
  </joint>
</robot>
"""
    path = Path(folder) / "hostile.urdf"
    path.write_text(text, encoding="utf-8")
    return path


def hostile_robot(folder: Path):
    from dlcc_pin.robot import load_robot

    return load_robot(hostile_urdf(folder), base="fixed", ee_frame=TIP)


def turning_result(payload_kg: float = 1.0):
    """A RecordedResult whose two runs turn the joint from 0 to 1 rad in 1 s."""
    from dlcc_pin.replay import RecordedResult, RecordedRun

    t = np.linspace(0.0, 1.0, 31)
    ee = np.c_[0.5 * np.cos(t), 0.5 * np.sin(t), np.zeros_like(t)]
    arrays = {"t": t, "q": t[:, None].copy(), "ee": ee, "ee_des": ee.copy()}
    run = RecordedRun(arrays=arrays, payload_kg=payload_kg)
    return RecordedResult(run, run, None, payload_kg, {})  # one run object: shared arrays


COLLADA = """<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>Z_UP</up_axis></asset>
  <library_images>
    <image id="own"><init_from>tex.png</init_from></image>
    <image id="outside"><init_from>../../secret.png</init_from></image>
    <image id="absolute"><init_from>{absolute}</init_from></image>
    <image id="web"><init_from>https://example.com/track.png</init_from></image>
  </library_images>
  <library_geometries><geometry id="tri"><mesh>
    <source id="pos"><float_array id="pos-a" count="9">0 0 0 0.5 0 0 0 0.05 0</float_array>
      <technique_common><accessor source="#pos-a" count="3" stride="3">
        <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
      </accessor></technique_common></source>
    <vertices id="v"><input semantic="POSITION" source="#pos"/></vertices>
    <triangles count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1 2</p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="s"><node id="n"><instance_geometry url="#tri"/>
  </node></visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""


def textured_robot_folder(folder: Path) -> Path:
    """``folder/secret.png`` (outside the robot) and ``folder/robot/hostile.urdf`` whose arm is the
    one-triangle Collada mesh ``meshes/arm.dae``, naming its own ``meshes/tex.png``, the secret
    (``../../secret.png`` and by absolute path) and a URL as textures; returns the URDF."""
    secret = Path(folder) / "secret.png"
    secret.write_bytes(b"SECRET-PIXELS")
    meshes = Path(folder) / "robot" / "meshes"
    meshes.mkdir(parents=True)
    (meshes / "tex.png").write_bytes(b"OWN-PIXELS")
    (meshes / "arm.dae").write_text(COLLADA.format(absolute=secret.resolve()), encoding="utf-8")
    return hostile_urdf(meshes.parent, mesh="meshes/arm.dae")
