"""A Robot from a URDF file: wheeled robots on the plane z = 0 (eqs. 1-2 from the file's links and joints).

What is read, and how:

- The kinematic tree from the root link (the one no joint has as child). The root link's origin is
  the pose point; q starts with (x, y, phi), its position and heading on the ground plane.
- ``fixed`` joints merge their child into the parent's rigid body: mass, centre of mass and inertia
  tensor are moved through the joint origin's xyz/rpy and summed with the parallel-axis theorem.
  Joints the caller names ``passive`` (a caster's swivel and wheel) are merged the same way, at zero
  angle: a passive caster is a frictionless support that adds mass and no constraint.
- A ``continuous`` or ``revolute`` joint with a horizontal axis (within ``AXIS_TOL`` rad; published
  URDFs write rpy="-1.57 0 0", horizontal only to 8e-4 rad) whose child has a cylinder or sphere
  collision (or a radius given by the caller) is a wheel. It rolls without slipping and does not
  slide along its axle. A wheel on the root body is driven: its angle is a coordinate (named after
  the joint), its rate an entry of nu, its torque an input (``tau_<joint>``). A wheel on another
  body (a trailer's) is free: it only keeps its body from sliding along the axle; its spin inertia is
  left out and its mass joins that body.
- A ``continuous`` or ``revolute`` joint with a vertical axis carries an articulated body (a trailer):
  its angle relative to the parent is a coordinate named after the joint.
- Parameters, with the file's values as nominal values: per body ``m_<link>``, ``xc_<link>`` (and
  ``yc_<link>`` where not 0) its centre of mass in its frame, ``I_<link>`` its inertia about the
  vertical through it; per driven wheel ``r_<joint>``, ``x_<joint>``/``y_<joint>`` (where not 0),
  ``m_<link>``, ``Ia_<link>`` (about the axle), ``Id_<link>`` (about a diameter); a mirror pair of
  driven wheels (same radius, mass, inertia, x; y = +-b) shares ``r_<stem>``, ``b_<stem>``,
  ``m_<stem>``, ``Ia_<stem>``, ``Id_<stem>`` named after what the two names have in common; the
  offset of an articulated joint ``x_<joint>`` (``y_<joint>``). Offsets of 0 in the file stay 0.
  Unknown by default: every body's mass, centre of mass and inertia and the driven wheels' masses and
  inertias (each term of M_bar nu_dot + V_bar nu must carry an unknown, eq. 8); the geometry (radii,
  track, joint offsets) is known.

Bad files stop with one line naming the file and what is wrong (:class:`UrdfError`); nothing is written.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sympy as sp

from nhcodegen.errors import ModelError

AXIS_TOL = 1e-2  # rad: an axis this close to horizontal (vertical) is taken as horizontal (vertical)
EXACT = 1e-12  # rad: a tilt below this is rounding (rpy = -pi/2 written to 16 digits), not worth a note
ZERO = 1e-12  # offsets below this (m) are structural zeros, not parameters
GROUND_TOL = 1e-3  # m: driven wheels whose lowest points differ by more than this do not stand on one plane


XACRO = "run xacro first (xacro FILE > robot.urdf)"


class UrdfError(ModelError):
    """A URDF file the front end cannot read as a wheeled robot on the plane."""


@dataclass
class _Inertial:
    mass: float
    com: np.ndarray  # in the link frame
    inertia: np.ndarray  # 3x3 about the centre of mass, in the link frame


@dataclass
class _Link:
    name: str
    inertial: _Inertial | None
    collisions: list[tuple[str, dict, np.ndarray, np.ndarray]]  # (kind, attributes, xyz, rotation)


@dataclass
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray
    R: np.ndarray
    axis: np.ndarray


@dataclass
class _Body:
    """A rigid group of links: its mass, centre of mass and inertia (about the centre of mass), in the
    frame of its first link."""

    name: str
    mass: float = 0.0
    first_moment: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia_origin: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # about the frame origin
    links: list[str] = field(default_factory=list)

    def add(self, inertial: _Inertial | None, R: np.ndarray, p: np.ndarray) -> None:
        """Add a link's inertial, the link's frame at (R, p) in this body's frame (parallel axes)."""
        if inertial is None or inertial.mass == 0.0:
            return
        m = inertial.mass
        c = p + R @ inertial.com
        Ic = R @ inertial.inertia @ R.T
        self.inertia_origin += Ic + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        self.mass += m
        self.first_moment += m * c

    @property
    def com(self) -> np.ndarray:
        return self.first_moment / self.mass

    @property
    def inertia_com(self) -> np.ndarray:
        c = self.com
        return self.inertia_origin - self.mass * (np.dot(c, c) * np.eye(3) - np.outer(c, c))


def _cos_sin(angle: float) -> tuple[float, float, float]:
    """(cos, sin, how far the angle was moved): exact 0 and +-1 for an angle within AXIS_TOL of a multiple of
    pi/2 (a file's 1.5707963267948966 or 1.57 means a quarter turn: math.cos of it leaves 6e-17, and 1.57
    8e-4 rad, which tilt axles, part a mirror pair and put round-off into A(q)); else math.cos, math.sin."""
    k = round(angle / (math.pi / 2))
    off = abs(angle - k * math.pi / 2)
    if off <= AXIS_TOL:
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[k % 4] + (off,)
    return math.cos(angle), math.sin(angle), 0.0


def _rpy(rpy: Sequence[float] | np.ndarray, moved: list[float] | None = None) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll), each angle within AXIS_TOL of a
    quarter turn taken as one (_cos_sin); ``moved`` collects how far."""
    (cr, sr, dr), (cp, sp_, dp), (cy, sy, dy) = (_cos_sin(float(a)) for a in rpy)
    if moved is not None:
        moved += [d for d in (dr, dp, dy) if d > EXACT]
    return np.array([[cy * cp, cy * sp_ * sr - sy * cr, cy * sp_ * cr + sy * sr],
                     [sy * cp, sy * sp_ * sr + cy * cr, sy * sp_ * cr - cy * sr],
                     [-sp_, cp * sr, cp * cr]])


def sanitize(name: str) -> str:
    """A URDF name as an identifier: other characters become '_', a leading digit gets 'j_'."""
    out = re.sub(r"\W", "_", name)
    return out if out and (out[0].isalpha() or out[0] == "_") else f"j_{out}"


class _Reader:
    """The parsed file: links, joints, the root; every error names the file."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.where = self.path.name
        self.quarter_turns: list[tuple[str, float]] = []  # origins whose rpy angles were taken as quarter turns
        self.limits: dict[str, tuple[float, float]] = {}  # revolute joints' <limit lower upper>
        self.no_axis: set[str] = set()  # joints without <axis>: URDF's default 1 0 0 is taken
        try:
            text = self.path.read_text()
        except OSError as exc:
            raise UrdfError(self.where, f"cannot read the URDF: {exc.strerror}") from None
        try:
            root = ET.fromstring(text)
        except ET.ParseError as exc:
            if "xacro:" in text:  # an undeclared xacro: prefix does not parse
                raise UrdfError(self.where, f"the file is a xacro macro (xacro: elements): {XACRO}") from None
            raise UrdfError(self.where, f"malformed XML: {exc}") from None
        for el in root.iter():  # comments are gone here: a published URDF may keep a commented xacro:include
            if isinstance(el.tag, str) and el.tag.startswith("{") and "xacro" in el.tag:
                raise UrdfError(self.where, f"the file is a xacro macro (a xacro:{el.tag.split('}')[1]} element): "
                                            f"{XACRO}")
            if any("${" in v or "$(" in v for v in el.attrib.values()):
                raise UrdfError(self.where, f"the file is a xacro macro (${{...}} in <{el.tag}>): {XACRO}")
        if root.tag != "robot":
            raise UrdfError(self.where, f"the root element is <{root.tag}>, expected <robot>")
        self.text = text
        self.robot_name = root.get("name", self.path.stem)
        self.links: dict[str, _Link] = {}
        for el in root.findall("link"):
            name = self._need(el, "name", "link")
            if name in self.links:
                raise UrdfError(self.where, f"two <link>s are named '{name}'")
            self.links[name] = _Link(name, self._inertial(el, name), self._collisions(el, name))
        self.joints: dict[str, _Joint] = {}
        for el in root.findall("joint"):
            jname = self._need(el, "name", "joint")
            if jname in self.joints:
                raise UrdfError(self.where, f"two <joint>s are named '{jname}'")
            self.joints[jname] = self._joint(el)
        parent_of: dict[str, str] = {}
        for j in self.joints.values():
            for role, link in (("parent", j.parent), ("child", j.child)):
                if link not in self.links:
                    raise UrdfError(self.where, f"joint '{j.name}' names {role} link '{link}', which the file does "
                                                "not define")
            if j.child in parent_of:
                raise UrdfError(self.where, f"link '{j.child}' is the child of two joints, '{parent_of[j.child]}' and "
                                            f"'{j.name}' (a URDF is a tree)")
            parent_of[j.child] = j.name
        children = set(parent_of)
        roots = [n for n in self.links if n not in children]
        if not roots and self.links:
            raise UrdfError(self.where, "no root link: every link is a joint's child, so the joints form a loop")
        if len(roots) != 1:
            raise UrdfError(self.where, f"expected one root link, found {len(roots)} ({', '.join(roots) or 'none'}): "
                                        "every link but the root must be a joint's child")
        self.root = roots[0]

    def _need(self, el, attr: str, what: str) -> str:
        v = el.get(attr)
        if v is None:
            raise UrdfError(self.where, f"a <{what}> without '{attr}'")
        return v

    def _floats(self, text: str | None, n: int, where: str, default: str) -> np.ndarray:
        try:
            vals = [float(x) for x in (text if text is not None else default).split()]
        except ValueError:
            raise UrdfError(self.where, f"{where}: {text!r} is not {'a number' if n == 1 else f'{n} numbers'}") from None
        if len(vals) != n or not all(math.isfinite(v) for v in vals):
            raise UrdfError(self.where, f"{where}: {text!r} is not {'a finite number' if n == 1 else f'{n} finite numbers'}")
        return np.array(vals)

    def _origin(self, el, where: str) -> tuple[np.ndarray, np.ndarray]:
        o = el.find("origin")
        xyz = self._floats(o.get("xyz") if o is not None else None, 3, f"{where} origin xyz", "0 0 0")
        rpy = self._floats(o.get("rpy") if o is not None else None, 3, f"{where} origin rpy", "0 0 0")
        moved: list[float] = []
        R = _rpy(rpy, moved)
        if moved:
            self.quarter_turns.append((where, max(moved)))
        return xyz, R

    def _inertial(self, el, name: str) -> _Inertial | None:
        i = el.find("inertial")
        if i is None:
            return None
        where = f"link '{name}' inertial"
        xyz, R = self._origin(i, where)
        m = i.find("mass")
        if m is None:
            raise UrdfError(self.where, f"{where} has no <mass>")
        mass = self._floats(m.get("value"), 1, f"{where} mass", "")[0]
        if mass < 0:
            raise UrdfError(self.where, f"{where}: mass {mass:g} < 0")
        t = i.find("inertia")
        if t is None:
            raise UrdfError(self.where, f"{where} has no <inertia>")
        g = {k: self._floats(t.get(k), 1, f"{where} {k}", "0")[0] for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        Il = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
        return _Inertial(mass, xyz, R @ Il @ R.T)  # the inertia in the link frame, about the centre of mass

    def _collisions(self, el, name: str) -> list:
        out = []
        for c in el.findall("collision"):
            xyz, R = self._origin(c, f"link '{name}' collision")
            g = c.find("geometry")
            for shape in list(g) if g is not None else []:
                out.append((shape.tag, dict(shape.attrib), xyz, R))
        return out

    def _joint(self, el) -> _Joint:
        name = el.get("name")
        jtype = self._need(el, "type", f"joint '{name}'")
        p, c = el.find("parent"), el.find("child")
        if p is None or c is None or p.get("link") is None or c.get("link") is None:
            raise UrdfError(self.where, f"joint '{name}' needs <parent link=...> and <child link=...>")
        xyz, R = self._origin(el, f"joint '{name}'")
        a = el.find("axis")
        if a is None or a.get("xyz") is None:
            self.no_axis.add(name)
        axis = self._floats(a.get("xyz") if a is not None else None, 3, f"joint '{name}' axis", "1 0 0")
        if np.linalg.norm(axis) == 0:
            raise UrdfError(self.where, f"joint '{name}' has the zero axis")
        lim = el.find("limit")
        if jtype == "revolute" and lim is not None and (lim.get("lower") is not None or lim.get("upper") is not None):
            lo = self._floats(lim.get("lower"), 1, f"joint '{name}' limit lower", "0")[0]
            hi = self._floats(lim.get("upper"), 1, f"joint '{name}' limit upper", "0")[0]
            self.limits[name] = (float(lo), float(hi))
        return _Joint(name, jtype, p.get("link"), c.get("link"), xyz, R, axis / np.linalg.norm(axis))


def _impossible_inertias(rd: _Reader) -> list[str]:
    """A note for each link whose inertia no rigid body has: a principal moment above the sum of the other
    two (ixx + iyy < izz for a diagonal one) or below zero. The derivation still uses it as written,
    but a physics engine refuses the file (MuJoCo: "inertia must satisfy A + B >= C")."""
    notes = []
    for name, link in rd.links.items():
        if link.inertial is None or link.inertial.mass <= 0:
            continue
        lam = np.linalg.eigvalsh(0.5 * (link.inertial.inertia + link.inertial.inertia.T))
        tol = 1e-9 * max(float(np.abs(lam).max()), 1e-300)
        if lam[0] < -tol or lam[2] > lam[0] + lam[1] + tol:
            notes.append(f"link '{name}': its inertia's principal moments {', '.join(f'{v:.3g}' for v in lam)} break "
                         "A + B >= C: no rigid body has them (used as written; MuJoCo refuses such a file)")
    return notes


def _no_axis(rd: _Reader, joints) -> str:
    """The end of an error about joint axes when some of ``joints`` have no <axis> (URDF then takes
    1 0 0, the x axis of the joint's frame, which a wheel's axle seldom is): empty otherwise."""
    missing = [j for j in dict.fromkeys(joints) if j in rd.no_axis]
    if not missing:
        return ""
    names = ", ".join(f"'{j}'" for j in missing)
    which = f"joints {names} have" if len(missing) > 1 else f"joint {names} has"
    return (f"; {which} no <axis>, so URDF's default 1 0 0 (the joint frame's x) was taken: give each wheel joint its "
            "<axis xyz=...>")


@dataclass
class _Wheel:
    joint: str
    body: str  # the body it belongs to
    p: np.ndarray  # its centre in the body's frame
    axis: np.ndarray  # horizontal unit axis in the body's frame
    radius: float | None
    mass: float
    Ia: float
    Id: float
    driven: bool


@dataclass
class _Articulation:
    joint: str
    parent: str
    body: str
    p: np.ndarray  # the joint's position in the parent body's frame
    yaw0: float  # the child's frame heading relative to the parent at zero angle
    sign: float  # +1 for an axis up, -1 down


@dataclass
class UrdfDescription:
    """What :func:`read_urdf` found: the keyword arguments of ``Robot(...)`` (``q`` as the list of
    coordinate names; ``Robot.from_urdf`` builds the Robot) and one note per decision (merged links,
    casters, axes taken as horizontal), for the command line and the closing report."""

    fields: dict
    notes: list[str]
    text: str
    where: str


def _stem(a: str, b: str) -> str:
    """What two names of a mirror pair have in common, word by word: 'wheel_left_joint',
    'wheel_right_joint' -> 'wheel_joint'; 'right_wheel', 'left_wheel' -> 'wheel'."""
    ta, tb = a.split("_"), b.split("_")
    i = 0
    while i < min(len(ta), len(tb)) and ta[i] == tb[i]:
        i += 1
    j = 0
    while j < min(len(ta), len(tb)) - i and ta[-1 - j] == tb[-1 - j]:
        j += 1
    words = [w for w in ta[:i] + (ta[len(ta) - j:] if j else []) if w]
    return sanitize("_".join(words)) if words else "wheels"


def read_urdf(path: str | Path, *, name: str | None = None, unknown: Sequence[str] | None = None,
              passive: Sequence[str] = (), wheel_radius: Mapping[str, float] | None = None) -> UrdfDescription:
    """The robot of a URDF file (see the module docstring), as the arguments of ``Robot(...)``;
    ``unknown`` names the parameters unknown to the controller (default: the masses, centres of mass
    and inertias), ``passive`` joints are merged as casters, ``wheel_radius`` gives radii by joint name.
    ``Robot.from_urdf`` is the usual way in."""
    rd = _Reader(Path(path))
    where = rd.where
    wheel_radius = dict(wheel_radius or {})
    passive = list(passive)
    for jn in [*passive, *wheel_radius]:
        if jn not in rd.joints:
            raise UrdfError(where, f"no joint '{jn}' in the file (joints: {', '.join(rd.joints) or 'none'})")
    notes: list[str] = [*_impossible_inertias(rd)]
    tilted: list[tuple[str, float, str]] = []
    bodies: dict[str, _Body] = {}
    wheels: list[_Wheel] = []
    arts: list[_Articulation] = []
    by_parent: dict[str, list[_Joint]] = {}
    for j in rd.joints.values():
        if j.parent not in rd.links or j.child not in rd.links:
            missing = j.parent if j.parent not in rd.links else j.child
            raise UrdfError(where, f"joint '{j.name}' names the link '{missing}', which the file does not define")
        by_parent.setdefault(j.parent, []).append(j)

    def merge(body: _Body, link: str, R: np.ndarray, p: np.ndarray, why: str) -> None:
        """Add ``link`` and everything below it rigidly to ``body`` (movable joints only where ``why``
        allows: passive joints, at zero angle)."""
        body.add(rd.links[link].inertial, R, p)
        body.links.append(link)
        for j in by_parent.get(link, []):
            if j.type in ("floating", "planar"):
                raise UrdfError(where, f"joint '{j.name}' is {j.type}: the root's pose is q's (x, y, phi) already; "
                                       "remove the joint")
            if j.type != "fixed" and why != "passive" and j.name not in passive:
                raise UrdfError(where, f"joint '{j.name}' ({j.type}) moves a link inside {why} '{body.name}'; "
                                       "name it passive or make it fixed")
            if j.type != "fixed":
                notes.append(f"{j.child}: merged into the body of {body.links[0]} at zero angle (passive joint '{j.name}', a "
                             "frictionless support)")
            elif why == "body":
                notes.append(f"{j.child}: fixed, merged into the body of {body.links[0]}")
            merge(body, j.child, R @ j.R, p + R @ j.xyz, "passive" if j.name in passive or why == "passive" else why)

    def visit(body: _Body, link: str, R: np.ndarray, p: np.ndarray) -> None:
        """Walk a body from ``link`` (frame (R, p) in the body's frame): merge fixed children, record wheels
        and articulated bodies."""
        body.add(rd.links[link].inertial, R, p)
        body.links.append(link)
        for j in by_parent.get(link, []):
            Rj, pj = R @ j.R, p + R @ j.xyz
            if j.type in ("floating", "planar"):
                raise UrdfError(where, f"joint '{j.name}' is {j.type}: the root's pose is q's (x, y, phi) already; "
                                       "remove the joint")
            if j.type == "prismatic":
                raise UrdfError(where, f"joint '{j.name}' is prismatic: only fixed, continuous and revolute joints "
                                       "are read (name it passive to merge it)")
            if j.type not in ("fixed", "continuous", "revolute"):
                raise UrdfError(where, f"joint '{j.name}' has the unknown type '{j.type}'")
            if j.type == "fixed" or j.name in passive:
                if j.type != "fixed":
                    notes.append(f"{j.child}: merged into the body of {body.links[0]} at zero angle (passive joint '{j.name}', a "
                                 "frictionless support)")
                else:
                    notes.append(f"{j.child}: fixed, merged into the body of {body.links[0]}")
                if j.type == "fixed":
                    visit(body, j.child, Rj, pj)
                else:
                    merge(body, j.child, Rj, pj, "passive")
                continue
            a = Rj @ j.axis
            tilt = math.asin(min(1.0, abs(a[2])))
            if tilt <= AXIS_TOL:  # a wheel
                if tilt > EXACT:
                    tilted.append((j.name, tilt, "horizontal"))
                a = np.array([a[0], a[1], 0.0]) / math.hypot(a[0], a[1])
                off = math.asin(min(1.0, abs(a[0])))  # from the body's y axis (its x points the way it drives)
                if off > AXIS_TOL:
                    frame = body.links[0] if body.links else j.parent
                    raise UrdfError(where, f"joint '{j.name}': its axle lies {math.degrees(off):.1f} deg off the y axis "
                                           f"of link '{frame}''s frame: the pose frame's x axis must point "
                                           "the way the robot drives (rotate that link's frame, or add a root link "
                                           f"whose x axis points forward){_no_axis(rd, [j.name])}")
                if off > EXACT:
                    tilted.append((j.name, off, "along the body's axes"))
                a = np.array([0.0, math.copysign(1.0, float(a[1])), 0.0])
                wheels.append(_wheel(rd, j, body, Rj, pj, a, wheel_radius, passive, merge, where))
            elif math.pi / 2 - tilt <= AXIS_TOL:  # an articulated body about a vertical axis
                if abs(Rj[2, 2]) < 1 - AXIS_TOL:
                    raise UrdfError(where, f"joint '{j.name}': the child's frame is tilted; an articulated body "
                                           "needs a level frame")
                if math.pi / 2 - tilt > EXACT:
                    tilted.append((j.name, math.pi / 2 - tilt, "vertical"))
                child = _Body(sanitize(j.child))
                bodies[child.name] = child
                arts.append(_Articulation(j.name, body.name, child.name, pj, math.atan2(Rj[1, 0], Rj[0, 0]),
                                          1.0 if a[2] > 0 else -1.0))
                visit(child, j.child, np.eye(3), np.zeros(3))
            else:
                raise UrdfError(where, f"joint '{j.name}': its axis is {math.degrees(tilt):.1f} deg from horizontal, "
                                       "neither a wheel (horizontal) nor an articulation (vertical)"
                                       f"{_no_axis(rd, [j.name])}")

    root = _Body(sanitize(rd.root))
    bodies[root.name] = root
    visit(root, rd.root, np.eye(3), np.zeros(3))
    limited = [j for j in [*(w.joint for w in wheels), *(a.joint for a in arts)] if j in rd.limits]
    if limited:
        notes.append(f"revolute {', '.join(f'{j} [{rd.limits[j][0]:g}, {rd.limits[j][1]:g}] rad' for j in limited)} "
                     "taken as continuous: the model has no joint limits (and the MuJoCo plant drops them)")
    if rd.quarter_turns:  # one line: published files write rpy="-1.57 0 0"
        notes.append(f"rpy angles of {', '.join(w for w, _ in rd.quarter_turns)} taken as multiples of pi/2 (off by up "
                     f"to {max(d for _, d in rd.quarter_turns):.1e} rad; tolerance {AXIS_TOL:g} rad)")
    for way in ("horizontal", "vertical", "along the body's axes"):
        some = [t for t in tilted if t[2] == way]
        if some:
            notes.append(f"axes of {', '.join(t[0] for t in some)} taken as {way} (off by up to "
                         f"{max(t[1] for t in some):.1e} rad; tolerance {AXIS_TOL:g} rad)")
    for b in bodies.values():
        if b.mass <= 0:
            raise UrdfError(where, f"link '{b.links[0]}' has no mass (no <inertial>, or mass 0; nor any link fixed "
                                   f"to it): body '{b.name}' needs a mass")
    driven = [w for w in wheels if w.driven]
    if not driven:
        raise UrdfError(where, "no wheel found: no continuous or revolute joint with a horizontal axis on the root "
                               f"link '{rd.root}' (or the links fixed to it)")
    return _build(rd, bodies, wheels, arts, notes, name, unknown)


def _wheel(rd, j, body, Rj, pj, a, wheel_radius, passive, merge, where) -> _Wheel:
    """A wheel: its subtree merged, its radius from a cylinder or sphere collision (or the caller)."""
    wb = _Body(sanitize(j.child))
    merge(wb, j.child, np.eye(3), np.zeros(3), "wheel")
    driven = body.name == sanitize(rd.root)
    axis_local = j.axis  # in the wheel's (the joint's) frame
    radius = wheel_radius.get(j.name)
    kinds = [kind for kind, _, _, _ in rd.links[j.child].collisions]
    # the wheel's own radius: its first cylinder or sphere collision's
    own = next(((kind, attrs, Rc) for kind, attrs, _, Rc in rd.links[j.child].collisions
                if kind in ("cylinder", "sphere") and "radius" in attrs), None)
    own_kind = own[0] if own is not None else ""
    own_radius = None if own is None else float(rd._floats(own[1]["radius"], 1, f"link '{j.child}' {own_kind} radius", "")[0])
    if radius is not None and own_radius is not None and abs(own_radius - radius) > 1e-9 * max(own_radius, radius):
        raise UrdfError(where, f"--wheel-radius {j.name}={radius:g} disagrees with the collision {own_kind} of "
                               f"'{j.child}' (radius {own_radius:g}): the MuJoCo plant rolls on that one; give "
                               "--wheel-radius only for a wheel without a cylinder or sphere, or fix the file")
    if radius is None and driven:  # a free wheel's radius does not enter the model
        if own is not None:
            if own_kind == "cylinder" and abs(abs(float(np.dot(own[2][:, 2], axis_local))) - 1) > AXIS_TOL:
                hint = _no_axis(rd, [j.name]) or f"; give --wheel-radius {j.name}=R"  # the axis first
                raise UrdfError(where, f"wheel '{j.name}': its collision cylinder's axis is not its joint's axis{hint}")
            radius = own_radius
        if radius is None:
            what = "only mesh collisions" if kinds and all(k == "mesh" for k in kinds) else (
                "no cylinder or sphere collision" if kinds else "no collision geometry")
            raise UrdfError(where, f"wheel '{j.name}' has no radius ({what} on '{j.child}'): give "
                                   f"--wheel-radius {j.name}=R")
    if radius is not None and not radius > 0:
        raise UrdfError(where, f"wheel '{j.name}': radius {radius:g} must be positive")
    if wb.mass <= 0 and driven:
        raise UrdfError(where, f"link '{j.child}' has no mass (no <inertial>, or mass 0): the driven wheel '{j.name}' "
                               "needs a mass and an axial inertia")
    if wb.mass > 0:
        if np.linalg.norm(wb.com) > 1e-6:
            raise UrdfError(where, f"link '{j.child}': the wheel's centre of mass is {np.linalg.norm(wb.com):.3g} m "
                                   f"from its joint '{j.name}' (a wheel's mass sits at its centre)")
        Ic = wb.inertia_com
        Ia = float(axis_local @ Ic @ axis_local)
        Id = float((np.trace(Ic) - Ia) / 2)
    else:
        Ia = Id = 0.0
    p = pj
    if driven and not Ia > 0:
        raise UrdfError(where, f"link '{j.child}': the driven wheel '{j.name}' has no inertia about its axle")
    return _Wheel(j.name, body.name, p, a, radius, wb.mass, Ia, Id, driven)


def _build(rd, bodies, wheels, arts, notes, name, unknown) -> UrdfDescription:
    """The symbolic robot: coordinates, A(q) from the wheels, T from the bodies, B on the driven wheels."""
    where = rd.where
    params: dict[sp.Symbol, float] = {}
    units: dict[str, str] = {"x": "m", "y": "m", "phi": "rad"}
    domains: dict[sp.Symbol, str] = {}

    def param(pname: str, value: float, unit: str, rule: str | None = None, zero_ok: bool = True):
        """A parameter named ``pname`` with the file's value; a structural 0 where the value is 0."""
        if zero_ok and abs(value) < ZERO:
            return sp.S.Zero
        s = sp.Symbol(pname)
        if s in params and params[s] != value:
            raise UrdfError(where, f"two items give the parameter '{pname}' (rename a link or joint)")
        params[s] = float(value)
        units[pname] = unit
        if rule:
            domains[s] = rule
        return s

    driven = [w for w in wheels if w.driven]
    wnames = [sanitize(w.joint) for w in driven]
    anames = [sanitize(a.joint) for a in arts]
    qnames = ["x", "y", "phi", *wnames, *anames]
    if len(set(qnames)) != len(qnames):
        raise UrdfError(where, f"joint names collide as coordinates ({', '.join(qnames)})")
    q = [sp.Symbol(n) for n in qnames]  # as Coordinates names them: q and <q>_dot
    qs = dict(zip(qnames, q, strict=True))
    dq = {v: sp.Symbol(f"{v}_dot") for v in q}

    def rate(e):
        return sum((sp.diff(e, v) * dq[v] for v in q), sp.S.Zero)

    # each body's planar pose (position, heading) as expressions of q
    pose = {sanitize(rd.root): (sp.Matrix([qs["x"], qs["y"]]), qs["phi"])}
    for a in arts:
        P, th = pose[a.parent]
        ox = param(f"x_{sanitize(a.joint)}", a.p[0], "m")
        oy = param(f"y_{sanitize(a.joint)}", a.p[1], "m")
        pose[a.body] = (P + _rot(th) * sp.Matrix([ox, oy]), th + _num(a.yaw0) + _num(a.sign) * qs[sanitize(a.joint)])
        units[sanitize(a.joint)] = "rad"

    T = sp.S.Zero
    root_name = sanitize(rd.root)
    default_unknown: list[sp.Symbol] = []
    for bname, b in bodies.items():
        free = [w for w in wheels if w.body == bname and not w.driven]  # free wheels' mass joins the body
        for w in free:
            if w.mass > 0:
                inert = _Inertial(w.mass, np.zeros(3), np.diag([w.Id, w.Id, w.Id]))
                b.add(inert, np.eye(3), w.p)
        c, Ic = b.com, b.inertia_com
        # named after its first link with a mass (a root 'base_footprint' without one: after 'base_link')
        label = sanitize(next((lk for lk in b.links if (rd.links[lk].inertial or _Inertial(0, c, Ic)).mass > 0),
                              b.links[0]))
        m = param(f"m_{label}", b.mass, "kg", "positive", zero_ok=False)
        xc = param(f"xc_{label}", c[0], "m", zero_ok=bname != root_name)
        yc = param(f"yc_{label}", c[1], "m")
        I = param(f"I_{label}", Ic[2, 2], "kg m^2", "positive", zero_ok=False)
        default_unknown += [s for s in (m, xc, yc, I) if isinstance(s, sp.Symbol)]
        P, th = pose[bname]
        Pc = P + _rot(th) * sp.Matrix([xc, yc])
        v = Pc.applyfunc(rate)
        T += m / 2 * (v[0] ** 2 + v[1] ** 2) + I / 2 * rate(th) ** 2
        notes.append(f"body {label}: links {', '.join(b.links)}; mass {b.mass:.6g} kg, centre of mass "
                     f"({c[0]:.6g}, {c[1]:.6g}) m, yaw inertia {Ic[2, 2]:.6g} kg m^2")

    # driven wheels: all on the ground, which the pose frame's z = const plane is parallel to
    ground = [(w, float(w.p[2]) - float(w.radius)) for w in driven]  # type: ignore[arg-type]
    low, high = min(ground, key=lambda g: g[1]), max(ground, key=lambda g: g[1])
    if high[1] - low[1] > GROUND_TOL:
        def said(g):
            return f"'{g[0].joint}' (centre at z = {float(g[0].p[2]):g} m, radius {g[0].radius:g} m)"
        raise UrdfError(where, f"the driven wheels do not stand on one ground plane: wheel {said(high)} touches it "
                               f"{high[1] - low[1]:.3g} m above wheel {said(low)}; check the radii and the joint origins")
    def wheel_inertial(stem: str, w: _Wheel) -> tuple:
        """A driven wheel's m_<stem>, Ia_<stem> (about the axle), Id_<stem> (about a diameter)."""
        return (param(f"m_{stem}", w.mass, "kg", "nonnegative", zero_ok=False),
                param(f"Ia_{stem}", w.Ia, "kg m^2", "positive", zero_ok=False),
                param(f"Id_{stem}", w.Id, "kg m^2", "nonnegative"))

    # a mirror pair shares its parameters: the geometry when the centres mirror each other, the radius,
    # mass and inertias where they are equal too (and a note says what is not shared, and why)
    shared = None
    if len(driven) == 2:
        w1, w2 = driven
        mirrored = (math.isclose(w1.p[0], w2.p[0], abs_tol=1e-9) and math.isclose(w1.p[1], -w2.p[1], abs_tol=1e-9)
                    and abs(w1.p[1]) > ZERO)
        if mirrored:
            same_r = w1.radius == w2.radius
            same_body = math.isclose(w1.mass, w2.mass) and math.isclose(w1.Ia, w2.Ia) and math.isclose(w1.Id, w2.Id)
            js, ls = _stem(w1.joint, w2.joint), _stem(rd.joints[w1.joint].child, rd.joints[w2.joint].child)
            radii = ([param(f"r_{js}", w1.radius, "m", "positive", zero_ok=False)] * 2 if same_r else  # type: ignore[arg-type]
                     [param(f"r_{sanitize(w.joint)}", w.radius, "m", "positive", zero_ok=False) for w in driven])  # type: ignore[arg-type]
            bb = param(f"b_{js}", abs(w1.p[1]), "m", "positive", zero_ok=False)
            xw = param(f"x_{js}", w1.p[0], "m")
            inertial = ([wheel_inertial(ls, w1)] * 2 if same_body else
                        [wheel_inertial(sanitize(rd.joints[w.joint].child), w) for w in driven])
            shared = [(r, xw, bb if w.p[1] > 0 else -bb, *mi) for w, r, mi in zip(driven, radii, inertial, strict=True)]
            for mi in (inertial[:1] if same_body else inertial):
                default_unknown += [s for s in mi if isinstance(s, sp.Symbol)]
            names = list(dict.fromkeys(str(s) for row in shared for s in (row[0], bb, xw, *row[3:])
                                       if isinstance(s, sp.Symbol)))
            if same_r and same_body:
                notes.append(f"wheels {w1.joint}, {w2.joint}: a mirror pair (radius {w1.radius:g} m, half track "
                             f"{abs(w1.p[1]):g} m), parameters {', '.join(names)}")
            else:
                differ = [*([f"radii {w1.radius:g} and {w2.radius:g} m"] if not same_r else []),
                          *([f"masses or inertias ({w1.mass:g} and {w2.mass:g} kg; about the axle {w1.Ia:g} and "
                             f"{w2.Ia:g}, a diameter {w1.Id:g} and {w2.Id:g} kg m^2)"] if not same_body else [])]
                notes.append(f"wheels {w1.joint}, {w2.joint}: mirrored on one axle (half track {abs(w1.p[1]):g} m) but "
                             f"their {' and '.join(differ)} differ, so each has its own; parameters {', '.join(names)}")
        else:
            notes.append(f"wheels {w1.joint}, {w2.joint}: not a mirror pair (centres at x = {w1.p[0]:g}, {w2.p[0]:g} m "
                         f"and y = {w1.p[1]:g}, {w2.p[1]:g} m), so each has its own parameters")
    if shared is None:
        shared = []
        for w in driven:
            j, lk = sanitize(w.joint), sanitize(rd.joints[w.joint].child)
            shared.append((param(f"r_{j}", w.radius, "m", "positive", zero_ok=False),  # type: ignore[arg-type]
                           param(f"x_{j}", w.p[0], "m"), param(f"y_{j}", w.p[1], "m"), *wheel_inertial(lk, w)))
            default_unknown += [s for s in shared[-1][3:] if isinstance(s, sp.Symbol)]
    rows: list[sp.Matrix] = []
    P0, th0 = pose[root_name]
    for w, (r, xw, yw, mw, Ia, Id), jn in zip(driven, shared, wnames, strict=True):
        Pw = P0 + _rot(th0) * sp.Matrix([xw, yw])
        v = Pw.applyfunc(rate)
        T += mw / 2 * (v[0] ** 2 + v[1] ** 2) + Id / 2 * rate(th0) ** 2 + Ia / 2 * dq[qs[jn]] ** 2
        ax = _rot(th0) * sp.Matrix([_num(w.axis[0]), _num(w.axis[1])])
        roll = sp.Matrix([ax[1], -ax[0]])  # axis x z: the direction a positive rate rolls the centre
        rows.append(sp.Matrix([[(roll.dot(v) - r * dq[qs[jn]]).expand()]]))
        rows.append(sp.Matrix([[ax.dot(v).expand()]]))
        units[jn] = "rad"
    for w in wheels:
        if w.driven:
            continue
        Pb, thb = pose[w.body]
        Pw = Pb + _rot(thb) * sp.Matrix([_num(w.p[0]), _num(w.p[1])])
        ax = _rot(thb) * sp.Matrix([_num(w.axis[0]), _num(w.axis[1])])
        rows.append(sp.Matrix([[ax.dot(Pw.applyfunc(rate)).expand()]]))
        notes.append(f"wheel {w.joint}: free (on {w.body}), no sliding along its axle; its spin inertia ({w.Ia:g} kg m^2 "
                     "about the axle) left out, which a physics engine keeps")
    A_full = sp.Matrix([[sp.trigsimp(row[0].coeff(dq[v])) for v in q] for row in rows])
    A = _independent_rows(A_full, q, params)
    n, m = len(qnames), A.rows
    if n - m > len(driven):
        raise UrdfError(where, f"the wheels leave {n - m} degree(s) of freedom for {len(driven)} driven wheel(s): a "
                               "motion no input drives (a driven wheel named --passive, or one wheel short?)"
                               f"{_no_axis(rd, [w.joint for w in wheels])}")
    if n - m != len(driven):
        raise UrdfError(where, f"the wheels leave {n - m} degree(s) of freedom for {len(driven)} driven wheel(s) "
                               "(skid steering or a blocked axle is not a rolling robot; name wheels passive)"
                               f"{_no_axis(rd, [w.joint for w in wheels])}")
    B = sp.zeros(n, len(driven))
    for k, jn in enumerate(wnames):
        B[qnames.index(jn), k] = 1
    names = [str(p) for p in params]
    if unknown is None:
        unk = default_unknown
    else:
        bad = [u for u in unknown if u not in names]
        if bad:
            raise UrdfError(where, f"--unknown names '{bad[0]}', not a parameter ({', '.join(names)})")
        unk = [sp.Symbol(u) for u in unknown]
    if name is not None and not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        raise UrdfError(where, f"--name {name!r}: a robot's name is a letter, then letters, digits and '_'")
    robot_name = name or (sanitize(rd.robot_name).lstrip("_") or sanitize(rd.path.stem).lstrip("_") or "robot")
    if not robot_name[0].isalpha():
        robot_name = f"r_{robot_name}"
    drawing: dict[str, object] = {"wheels": [(float(w.p[0]), float(w.p[1]), float(w.radius))  # type: ignore[arg-type]
                                             for w in driven]}
    box = next((attrs for kind, attrs, _, _ in rd.links[rd.root].collisions if kind == "box"), None)
    if box is not None:
        size = [float(x) for x in box.get("size", "0 0 0").split()]
        if len(size) == 3 and size[0] > 0 and size[1] > 0:
            drawing["body"] = (size[0], size[1])
    tau = tuple(f"tau_{j}" for j in wnames)
    nu = tuple(f"nu_{j}" for j in wnames)
    units.update({t: "N m" for t in tau})
    units.update({v: "rad/s" for v in nu})
    fields = dict(name=robot_name, description=f"From {rd.path.name} (URDF robot '{rd.robot_name}').", q=qnames,
                  pose=(qs["x"], qs["y"], qs["phi"]), A=A, T=T, U=0, B=B, parameters=params, unknown=unk,
                  independent_velocities=[qs[j] for j in wnames], domains=domains, input_names=tau,
                  nu_names=nu, units=units, drawing=drawing)
    return UrdfDescription(fields, notes, rd.text, where)


def _num(x: float):
    """A float, or an exact 0/+-1 where it is one (so that A(q) stays free of 1.0*)."""
    return sp.Integer(round(x)) if abs(x) in (0.0, 1.0) else sp.Float(x)


def _rot(th) -> sp.Matrix:
    c, s = sp.cos(th), sp.sin(th)
    return sp.Matrix([[c, -s], [s, c]])


def _independent_rows(A: sp.Matrix, q, params) -> sp.Matrix:
    """The rows of A(q) that are independent at a random configuration (coaxial wheels repeat the
    no-sliding constraint of their axle)."""
    rng = np.random.default_rng(0)
    point = {s: float(rng.uniform(-1, 1)) for s in q}
    num = np.array(A.subs({**params, **point}).evalf(), dtype=float)
    keep: list[int] = []
    for i in range(A.rows):
        if np.linalg.matrix_rank(num[[*keep, i]], tol=1e-9) == len(keep) + 1:
            keep.append(i)
    return A.extract(keep, list(range(A.cols)))
