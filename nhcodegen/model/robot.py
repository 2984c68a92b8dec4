"""The user's description of a nonholonomic robot (eqs. 1-2).

A robot is stated by its generalized coordinates q, the constraint matrix A(q) of A(q) q_dot = 0,
either its kinetic and potential energy T(q, q_dot), U(q) or M(q), V(q, q_dot), G(q) directly, the
input matrix B(q), its physical parameters (which of them are unknown to the controller), and the
choice of the reduced velocities nu: either the coordinates whose rates are taken as independent
velocities (S is then computed from A) or an explicit S(q).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import sympy as sp

from nhcodegen.domains import check_domains, in_domain
from nhcodegen.errors import ModelError


def _check_drawing(drawing, params: set[str], model: str, coordinates: frozenset[str] | set[str] = frozenset()) -> dict:
    """The drawing declaration with every length a number or a (signed) parameter name; a trailer's
    ``angle`` is one of the coordinates (its absolute heading)."""
    def length(v, where):
        if isinstance(v, int | float) and not isinstance(v, bool):
            return float(v)
        if isinstance(v, str) and v.lstrip("-") in params:
            return v
        raise ModelError(model, f"drawing: {where} must be a number or a parameter name, got {v!r}")

    def shapes(d: dict, where: str, out: dict) -> None:
        if "body" in d:
            v = d["body"]
            if not isinstance(v, tuple | list) or len(v) != 2:
                raise ModelError(model, f"drawing: {where}body must be (length, width)")
            out["body"] = tuple(length(x, f"{where}body") for x in v)
        if "wheels" in d:
            v = d["wheels"]
            if not isinstance(v, list | tuple) or not all(isinstance(w, tuple | list) and len(w) == 3 for w in v):
                raise ModelError(model, f"drawing: {where}wheels must be a list of (x, y, radius)")
            out["wheels"] = tuple(tuple(length(x, f"{where}wheel") for x in w) for w in v)

    out: dict = {}
    for k in dict(drawing):
        if k not in ("body", "offset", "wheels", "trailers"):
            raise ModelError(model, f"drawing: unknown key '{k}' (body, offset, wheels, trailers)")
    shapes(dict(drawing), "", out)
    if "offset" in drawing:
        out["offset"] = length(drawing["offset"], "offset")
    if "trailers" in drawing:
        trailers = drawing["trailers"]
        if not isinstance(trailers, list | tuple) or not all(isinstance(t, dict) for t in trailers):
            raise ModelError(model, "drawing: trailers must be a list of {angle, hitch, length[, body, wheels]}")
        outs = []
        for i, t in enumerate(trailers, 1):
            where = f"trailer {i}: "
            extra = sorted(set(t) - {"angle", "hitch", "length", "body", "wheels"})
            if extra or "angle" not in t or "length" not in t:
                raise ModelError(model, f"drawing: {where}needs angle and length (and may give hitch, body, wheels)"
                                        + (f"; unknown key '{extra[0]}'" if extra else ""))
            if t["angle"] not in coordinates:
                raise ModelError(model, f"drawing: {where}angle must be a coordinate (its heading), got {t['angle']!r}")
            one = {"angle": t["angle"], "hitch": length(t.get("hitch", 0.0), f"{where}hitch"),
                   "length": length(t["length"], f"{where}length")}
            shapes(t, where, one)
            outs.append(one)
        out["trailers"] = tuple(outs)
    return {k: out[k] for k in drawing}  # in the order declared


class Coordinates:
    """Generalized coordinates q with their rates q_dot, named ``<name>_dot``.

    >>> q = Coordinates("x y phi")
    >>> q.q, q.dq
    ((x, y, phi), (x_dot, y_dot, phi_dot))
    """

    def __init__(self, names: str | Sequence[str]) -> None:
        if isinstance(names, str):
            names = names.split()
        names = list(names)
        if not names:
            raise ValueError("Coordinates: at least one coordinate is needed")
        if len(set(names)) != len(names):
            raise ValueError(f"Coordinates: repeated name in {names}")
        self.q: tuple[sp.Symbol, ...] = tuple(sp.Symbol(n) for n in names)
        self.dq: tuple[sp.Symbol, ...] = tuple(sp.Symbol(f"{n}_dot") for n in names)

    def __len__(self) -> int:
        return len(self.q)

    def __iter__(self):
        return iter(self.q)


def _matrix(value, name: str, model: str) -> sp.Matrix:
    try:
        return sp.Matrix(value)
    except Exception as exc:  # sympy raises many kinds here
        raise ModelError(model, f"{name} is not a matrix: {exc}") from None


@dataclass
class Robot:
    """A robot description; see the module docstring.

    Parameters
    ----------
    name:
        identifier used for generated/<name>/ and the C prefix.
    q:
        the generalized coordinates (eq. 20).
    A:
        the m x n constraint matrix of A(q) q_dot = 0 (eq. 24).
    B:
        the n x r input matrix of eq. (1).
    T, U:
        kinetic energy T(q, q_dot) and potential energy U(q); or give M (and optionally V, G).
    parameters:
        the physical parameters with their nominal (true) values.
    unknown:
        the parameters unknown to the controller; all others are known constants.
    independent_velocities:
        coordinates whose rates form nu (S is then the null space of A solved for the others);
    S:
        or an explicit n x (n-m) matrix S(q) (eq. 4).
    nu_names:
        names of the entries of nu; default nu1, nu2, ...
    pose:
        (optional) the coordinates of the planar pose (x, y, heading) of the point the controller
        tracks; the runtime draws the x-y path and the animation from it.
    drawing:
        (optional) how animations draw the robot around its pose, in the body frame (x ahead, y to
        the left), lengths in m given as numbers or parameter names ("b", "-b"): ``{"body": (length,
        width), "offset": x of the body's centre, "wheels": [(x, y, radius), ...], "trailers": [...]}``.
        Each trailer is ``{"angle": its heading coordinate, "hitch": distance of the hitch behind the
        pose point (or behind the previous trailer's axle), "length": hitch to axle, "body": ...,
        "wheels": ...}`` with body and wheels in its own frame around its axle; the x-y figure draws
        each axle's path, the animation each trailer.
    domains:
        (optional) the admissible values of parameters: "positive", "nonnegative", "nonzero" or an
        interval (low, high); scenarios and sweeps outside them are refused before a run.
    plant_model:
        (optional) a MuJoCo model of the robot, an MJCF (``.xml``) or URDF (``.urdf``) file, relative to
        the description's folder; ``nhcodegen derive`` copies it into the generated folder and declares
        it as PLANT_MODEL, the model a scenario's ``[plant] kind = "mujoco"`` builds by default.
    holonomic:
        (optional) holonomic constraints f(q) = 0 (expressions of q and the parameters, e.g. a
        bicycle's front contact on the ground); their gradients df/dq join A as further rows, the
        generated ``holonomic`` function evaluates f, and the runtime makes initial states consistent
        and reports the drift of f along a run.
    """

    name: str
    q: Coordinates
    A: sp.Matrix
    B: sp.Matrix
    parameters: Mapping[sp.Symbol, float]
    unknown: Sequence[sp.Symbol] = ()
    T: sp.Expr | None = None
    U: sp.Expr | None = None
    M: sp.Matrix | None = None
    V: sp.Matrix | None = None
    G: sp.Matrix | None = None
    independent_velocities: Sequence[sp.Symbol] | None = None
    S: sp.Matrix | None = None
    nu_names: Sequence[str] = ()
    input_names: Sequence[str] = ()
    units: Mapping[str, str] = field(default_factory=dict)
    description: str = ""
    pose: Sequence[sp.Symbol] | None = None
    domains: Mapping[sp.Symbol, object] = field(default_factory=dict)
    drawing: Mapping[str, object] = field(default_factory=dict)
    plant_model: str | None = None
    holonomic: Sequence[sp.Expr] = ()

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ModelError(self.name, "the robot's name must be a Python identifier")
        n = len(self.q)
        self.A = _matrix(self.A, "A(q)", self.name)
        self.B = _matrix(self.B, "B(q)", self.name)
        if self.A.cols != n:
            raise ModelError(self.name, f"A(q) has {self.A.cols} columns, expected {n} (one per coordinate)")
        if self.B.rows != n:
            raise ModelError(self.name, f"B(q) has {self.B.rows} rows, expected {n}")
        self.holonomic = self._holonomic_rows()
        self.parameters = {sp.Symbol(str(k)): float(v) for k, v in dict(self.parameters).items()}
        self.unknown = tuple(sp.Symbol(str(u)) for u in self.unknown)
        twice = sorted({str(u) for u in self.unknown if self.unknown.count(u) > 1})
        if twice:
            raise ModelError(self.name, f"unknown names {', '.join(twice)} twice")
        for u in self.unknown:
            if u not in self.parameters:
                raise ModelError(self.name, f"unknown parameter '{u}' is not among the parameters")
        if (self.T is None) == (self.M is None):
            raise ModelError(self.name, "give either the kinetic energy T or the mass matrix M, not both or neither")
        if self.M is not None:
            self.M = _matrix(self.M, "M(q)", self.name)
            if self.M.shape != (n, n):
                raise ModelError(self.name, f"M(q) is {self.M.shape[0]}x{self.M.shape[1]}, expected {n}x{n}")
            if self.V is not None:
                self.V = _matrix(self.V, "V(q, q_dot)", self.name)
            if self.G is not None:
                self.G = _matrix(self.G, "G(q)", self.name)
        else:
            self.T = sp.sympify(self.T)
            self.U = sp.sympify(self.U if self.U is not None else 0)
        if (self.independent_velocities is None) == (self.S is None):
            raise ModelError(self.name, "give either independent_velocities or an explicit S, not both or neither")
        if self.S is not None:
            self.S = _matrix(self.S, "S(q)", self.name)
            if self.S.rows != n:
                raise ModelError(self.name, f"S(q) has {self.S.rows} rows, expected {n}")
            k = self.S.cols
        else:
            idx = list(self.independent_velocities or ())
            for c in idx:
                if c not in self.q.q:
                    raise ModelError(self.name, f"independent velocity '{c}' is not a coordinate")
            k = len(idx)
        if k != n - self.A.rows:
            raise ModelError(self.name, f"nu has {k} entries, expected n - m = {n} - {self.A.rows} = {n - self.A.rows}")
        self.nu_names = tuple(self.nu_names) if self.nu_names else tuple(f"nu{i + 1}" for i in range(k))
        if len(self.nu_names) != k:
            raise ModelError(self.name, f"nu_names has {len(self.nu_names)} names, expected {k}")
        self.input_names = tuple(self.input_names) if self.input_names else tuple(f"tau{i + 1}" for i in range(self.B.cols))
        if len(self.input_names) != self.B.cols:
            raise ModelError(self.name, f"input_names has {len(self.input_names)} names, expected {self.B.cols}")
        if self.pose is not None:
            self.pose = tuple(sp.Symbol(str(p)) for p in self.pose)
            if len(self.pose) != 3 or any(p not in self.q.q for p in self.pose):
                raise ModelError(self.name, "pose must name three coordinates (x, y, heading)")
        if self.plant_model is not None:
            self.plant_model = str(self.plant_model)
            if not self.plant_model.endswith((".xml", ".urdf")):
                raise ModelError(self.name, f"plant_model must be an MJCF (.xml) or URDF (.urdf) file, got "
                                            f"{self.plant_model!r}")
        self._check_names_distinct()
        self.domains = check_domains(self.domains, self.parameters, self.name)
        self.drawing = _check_drawing(self.drawing, {str(p) for p in self.parameters}, self.name,
                                      {str(c) for c in self.q.q})
        for k, v in self.parameters.items():
            if not math.isfinite(v):
                raise ModelError(self.name, f"parameter '{k}' has the non-finite value {v}")
            rule = self.domains.get(str(k))
            if rule and not in_domain(v, rule):
                raise ModelError(self.name, f"parameter '{k}' = {v:g} is outside its domain ({rule})")
        known_syms = set(self.q.q) | set(self.q.dq) | set(self.parameters)
        for label, obj in (("A(q)", self.A), ("B(q)", self.B), ("T", self.T), ("U", self.U), ("M(q)", self.M),
                           ("V(q, q_dot)", self.V), ("G(q)", self.G), ("S(q)", self.S)):
            if obj is None:
                continue
            stray = sorted(str(s) for s in sp.sympify(obj).free_symbols - known_syms)
            if stray:
                raise ModelError(self.name, f"{label} contains undeclared symbol(s) {', '.join(stray)}")

    def _check_names_distinct(self) -> None:
        """Every name one thing: a parameter named like a coordinate, a rate, an entry of nu or an input
        (or two of those alike) would be one symbol in the derivation, and the generated code would read
        the parameter's value where the state is meant (both backends agreeing on the wrong result)."""
        roles: dict[str, str] = {}
        for role, names in (("a coordinate", [str(c) for c in self.q.q]),
                            ("a rate of a coordinate", [str(c) for c in self.q.dq]),
                            ("an entry of nu", list(self.nu_names)),
                            ("a rate of nu", [f"{v}_dot" for v in self.nu_names]),
                            ("an input", list(self.input_names)),
                            ("a parameter", [str(k) for k in self.parameters])):
            for n in names:
                if n in roles:
                    raise ModelError(self.name, f"'{n}' names both {roles[n]} and {role}: give the "
                                                f"{role.split(' ', 1)[1]} a name of its own")
                roles[n] = role

    def _holonomic_rows(self) -> tuple[sp.Expr, ...]:
        """The holonomic constraints f(q), each checked; their gradients appended to A."""
        fs = self.holonomic
        if isinstance(fs, sp.Expr | int | float):
            fs = [fs]
        out = []
        rates = set(self.q.dq)
        allowed = set(self.q.q) | {sp.Symbol(str(k)) for k in dict(self.parameters)}
        for i, f in enumerate(fs, 1):
            try:
                f = sp.sympify(f)
            except (sp.SympifyError, TypeError) as exc:
                raise ModelError(self.name, f"holonomic constraint {i} is not an expression: {exc}") from None
            if not isinstance(f, sp.Expr) or f.free_symbols & rates:
                raise ModelError(self.name, f"holonomic constraint {i} must be an expression of q only (f(q) = 0)")
            stray = sorted(str(s) for s in f.free_symbols - allowed)
            if stray:
                raise ModelError(self.name, f"holonomic constraint {i} contains undeclared symbol(s) {', '.join(stray)}")
            if not f.free_symbols & set(self.q.q):
                raise ModelError(self.name, f"holonomic constraint {i} does not depend on q")
            out.append(f)
        if out:
            grad = sp.Matrix([[sp.diff(f, qk) for qk in self.q.q] for f in out])
            self.A = sp.Matrix.vstack(self.A, grad) if self.A.rows else grad
        return tuple(out)

    @classmethod
    def from_urdf(cls, path, *, name: str | None = None, unknown: Sequence[str] | None = None,
                  passive: Sequence[str] = (), wheel_radius: Mapping[str, float] | None = None,
                  notes: list[str] | None = None) -> Robot:
        """The robot of a URDF file (nhcodegen/model/urdf.py says what is read and how): ``name`` (default
        the file's robot name), the ``unknown`` parameters (default every mass, centre of mass and
        inertia; the geometry known), ``passive`` joints merged as casters, ``wheel_radius`` {joint: R}
        where the file gives none; ``notes``, a list, receives one line per decision the reader made."""
        from nhcodegen.model.urdf import UrdfError, read_urdf

        found = read_urdf(path, name=name, unknown=unknown, passive=passive, wheel_radius=wheel_radius)
        if notes is not None:
            notes.extend(found.notes)
        try:
            return cls(**{**found.fields, "q": Coordinates(found.fields["q"])})
        except ModelError as exc:
            raise UrdfError(found.where, str(exc)) from None

    @property
    def n(self) -> int:
        """n, the number of generalized coordinates."""
        return len(self.q)

    @property
    def m(self) -> int:
        """m, the number of constraints (rows of A)."""
        return self.A.rows

    @property
    def known(self) -> tuple[sp.Symbol, ...]:
        """The known physical parameters, in declaration order."""
        return tuple(p for p in self.parameters if p not in self.unknown)

    @property
    def nu(self) -> tuple[sp.Symbol, ...]:
        """The symbols of nu (eq. 4)."""
        return tuple(sp.Symbol(s) for s in self.nu_names)

    @property
    def nu_dot(self) -> tuple[sp.Symbol, ...]:
        """The symbols of nu_dot, named ``<nu>_dot``."""
        return tuple(sp.Symbol(f"{s}_dot") for s in self.nu_names)
