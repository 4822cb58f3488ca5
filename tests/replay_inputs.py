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
    run = RecordedRun(
        arrays={"t": t, "q": t[:, None], "ee": ee, "ee_des": ee}, payload_kg=payload_kg
    )
    return RecordedResult(run, run, None, payload_kg, {})
