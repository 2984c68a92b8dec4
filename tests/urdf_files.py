"""URDF texts written fresh for the tests: small building blocks, and the shipped files' paths."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "derive" / "urdf" / "fukao2000.urdf"
CART = ROOT / "derive" / "urdf" / "cart.urdf"


def inertial(mass: float, ixx: float, iyy: float, izz: float, xyz: str = "0 0 0", rpy: str = "0 0 0") -> str:
    return (f'<inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>')


def link(name: str, body: str = "", collision: str = "", collision_rpy: str = "0 0 0") -> str:
    col = (f'<collision><origin xyz="0 0 0" rpy="{collision_rpy}"/><geometry>{collision}</geometry></collision>'
           if collision else "")
    return f'<link name="{name}">{body}{col}</link>'


def joint(name: str, kind: str, parent: str, child: str, xyz: str = "0 0 0", rpy: str = "0 0 0",
          axis: str = "0 1 0") -> str:
    limit = '<limit lower="-3" upper="3" effort="1" velocity="1"/>' if kind == "revolute" else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{limit}</joint>')


def wheel(side: str, y: float, parent: str = "chassis", radius: float = 0.1, collision: str | None = None,
          axis: str = "0 1 0", rpy: str = "0 0 0", x: float = 0.0, with_inertial: bool = True) -> str:
    col = collision if collision is not None else f'<cylinder radius="{radius}" length="0.04"/>'
    body = inertial(0.5, 0.002, 0.004, 0.002) if with_inertial else ""
    if axis == "0 0 1":  # a wheel written along z (rpy about x turns it horizontal)
        body = inertial(0.5, 0.002, 0.002, 0.004) if with_inertial else ""
    turn = {"0 1 0": "1.5707963267948966 0 0", "1 0 0": "0 1.5707963267948966 0"}.get(axis, "0 0 0")  # z along the axle
    return link(f"wheel_{side}", body, col, turn) + joint(
        f"wheel_{side}_joint", "continuous", parent, f"wheel_{side}", f"{x} {y} 0.1", rpy, axis)


def robot(*parts: str, name: str = "fresh") -> str:
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n' + "\n".join(parts) + "\n</robot>\n"


CHASSIS = link("chassis", inertial(5.0, 0.1, 0.1, 0.2, xyz="0.1 0 0.1"))
DIFF = robot(CHASSIS, wheel("right", -0.25), wheel("left", 0.25))


def trailer() -> str:
    """The paper's robot towing an on-axle trailer, as derive/tractor_trailer.py states it: the hitch
    h = 0.2 m behind P0 (a revolute joint about z), the trailer's axle L = 1 m behind the hitch, trailer
    and wheels 10 kg with the centre of mass on the axle, 2 kg m^2 about the vertical through it."""
    text = PAPER.read_text().replace("</robot>", "")
    parts = [
        joint("hitch", "revolute", "chassis", "trailer", "-0.2 0 0.3", axis="0 0 1"),
        # 9 kg + two 0.5 kg wheels 0.5 m out: 1.73 + 2 (0.01 + 0.5 * 0.25) = 2.0 kg m^2 about the axle's centre
        link("trailer", inertial(9.0, 1.0, 1.0, 1.73, xyz="-1.0 0 0.1")),
        link("trailer_left_wheel", inertial(0.5, 0.01, 0.02, 0.01), '<cylinder radius="0.2" length="0.05"/>'),
        joint("trailer_left_wheel_joint", "continuous", "trailer", "trailer_left_wheel", "-1.0 0.5 -0.1"),
        link("trailer_right_wheel", inertial(0.5, 0.01, 0.02, 0.01), '<cylinder radius="0.2" length="0.05"/>'),
        joint("trailer_right_wheel_joint", "continuous", "trailer", "trailer_right_wheel", "-1.0 -0.5 -0.1"),
    ]
    return text.replace('<robot name="fukao2000">', '<robot name="towing">') + "\n".join(parts) + "\n</robot>\n"


def read(path, **options) -> SimpleNamespace:
    """Robot.from_urdf with the reader's notes: ``.robot``, ``.notes``."""
    from nhcodegen.model import Robot

    notes: list[str] = []
    return SimpleNamespace(robot=Robot.from_urdf(path, notes=notes, **options), notes=notes)
