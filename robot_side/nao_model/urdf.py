"""Generate the mesh-free Nao URDF from :mod:`robot_side.nao_model.params`.

The URDF is a string built here; :func:`write_urdf` puts it in a temporary directory for
PyBullet (which loads from a path) and nothing else on disk is needed: every geometry is a
primitive, so the file references no mesh or package.
"""

from __future__ import annotations

import functools
import tempfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from robot_side.nao_model.body import BODY_JOINTS
from robot_side.nao_model.params import LINKS, SHAPES, Shape

ROBOT_NAME = "nao_h25_v5_mrmc"
_JOINT_SPECS = {j.name: j for j in BODY_JOINTS}


def _v(values: tuple[float, ...]) -> str:
    return " ".join(f"{x:.9g}" for x in values)


def _geometry(shape: Shape) -> str:
    if shape.kind == "box":
        return f'<box size="{_v(shape.size)}"/>'
    if shape.kind == "sphere":
        return f'<sphere radius="{shape.size[0]:.9g}"/>'
    if shape.kind in ("capsule", "cylinder"):
        return f'<{shape.kind} radius="{shape.size[0]:.9g}" length="{shape.size[1]:.9g}"/>'
    raise ValueError(f"unknown shape kind {shape.kind!r}")


def _shapes_xml(link_name: str) -> list[str]:
    out = []
    for k, shape in enumerate(SHAPES.get(link_name, ())):
        origin = f'<origin xyz="{_v(shape.xyz_m)}" rpy="{_v(shape.rpy_rad)}"/>'
        geom = _geometry(shape)
        out.append(
            f'    <visual name="{link_name}_v{k}">{origin}<geometry>{geom}</geometry>'
            f'<material name="{link_name}_m{k}"><color rgba="{_v(shape.rgba)}"/></material></visual>'
        )
        if shape.collide:
            out.append(f'    <collision name="{link_name}_c{k}">{origin}<geometry>{geom}</geometry></collision>')
    return out


@functools.cache
def nao_urdf() -> str:
    """The whole model as URDF text (torso is the root link); built once per process, as
    :mod:`robot_side.nao_model.params` is."""
    lines = ['<?xml version="1.0"?>', f"<robot name={quoteattr(ROBOT_NAME)}>"]
    for link in LINKS:
        lines.append(f"  <link name={quoteattr(link.name)}>")
        if link.inertial is not None:
            i = link.inertial
            ixx, ixy, ixz, iyy, iyz, izz = i.inertia_kgm2
            lines.append(
                f'    <inertial><origin xyz="{_v(i.com_m)}" rpy="0 0 0"/><mass value="{i.mass_kg:.9g}"/>'
                f'<inertia ixx="{ixx:.9g}" ixy="{ixy:.9g}" ixz="{ixz:.9g}" iyy="{iyy:.9g}" '
                f'iyz="{iyz:.9g}" izz="{izz:.9g}"/></inertial>'
            )
        else:
            # Frames are massless in the reference; PyBullet wants a positive mass on every
            # link, so they get a negligible one (fixed joints make them part of the parent).
            lines.append(
                '    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1e-06"/>'
                '<inertia ixx="1e-11" ixy="0" ixz="0" iyy="1e-11" iyz="0" izz="1e-11"/></inertial>'
            )
        lines.extend(_shapes_xml(link.name))
        lines.append("  </link>")
        if link.parent is None:
            continue
        lines.append(f"  <joint name={quoteattr(link.joint)} type={quoteattr(link.joint_type)}>")
        lines.append(f"    <parent link={quoteattr(link.parent)}/><child link={quoteattr(link.name)}/>")
        lines.append(f'    <origin xyz="{_v(link.origin_xyz_m)}" rpy="{_v(link.origin_rpy_rad)}"/>')
        if link.joint_type == "revolute":
            spec = _JOINT_SPECS[link.joint]
            lines.append(f'    <axis xyz="{_v(link.axis)}"/>')
            lines.append(
                f'    <limit lower="{spec.lower_rad:.9g}" upper="{spec.upper_rad:.9g}" '
                f'effort="{spec.max_effort_nm:.9g}" velocity="{spec.max_velocity_radps:.9g}"/>'
            )
        lines.append("  </joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def write_urdf(directory: str | Path | None = None) -> Path:
    """Write :func:`nao_urdf` to ``directory`` (a new temporary one if None); return the path."""
    directory = Path(directory) if directory is not None else Path(tempfile.mkdtemp(prefix="mrmc-nao-"))
    path = directory / f"{ROBOT_NAME}.urdf"
    path.write_text(nao_urdf())
    return path
