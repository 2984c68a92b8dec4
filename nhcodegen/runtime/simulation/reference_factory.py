"""The references (and a plant's inputs) a scenario's [reference] / [inputs] table describes, one
factory per kind: paper, constant, expression, sampled (a CSV file), waypoints (a planned path)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from nhcodegen.errors import NhcodegenError, ScenarioError
from nhcodegen.runtime.scenario_values import check_keys, number
from nhcodegen.runtime.simulation.reference import ConstantReference, ExpressionReference, SampledReference
from nhcodegen.runtime.simulation.scenario import where
from nhcodegen.runtime.simulation.scenario_files import loads, shipped_reference

REFERENCE_KINDS = ("paper", "constant", "expression", "sampled", "waypoints")
PATH_SPACING = 0.05  # m between the points a waypoint polyline is resampled at
MAX_PATH_POINTS = 200_000  # the budget of those points (10 km of path), checked before any is computed
INPUT_KINDS = ("constant", "expression", "sampled")


def _sampled(spec: dict, names, section: str, src: str, base: Path | None):
    path = Path(str(spec.get("file", "")))
    if not path.is_absolute() and base is not None:
        path = base / path
    if not spec.get("file") or not path.is_file():
        raise ScenarioError(f"{where(src)}: key '{section}.file': no such file {path}")
    label = f"{where(src)}: {section} file {path.name}"
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{label}: cannot read it ({exc.__class__.__name__})") from None
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines:
        raise ScenarioError(f"{label} is empty: it needs a header (t, {', '.join(names)}) and at least 2 rows")
    header = [c.strip() for c in lines[0].split(",")]
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise ScenarioError(f"{label}: the column '{dup[0]}' appears {header.count(dup[0])} times in the header")
    if len(lines) < 3:
        raise ScenarioError(f"{label} has {len(lines) - 1} row(s) of data; a sampled reference needs at least 2")
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arr = np.genfromtxt(path, delimiter=",", names=True, invalid_raise=True)
    except ValueError as exc:
        first = str(exc).strip().splitlines()[-1] if str(exc).strip() else "unreadable"
        raise ScenarioError(f"{where(src)}: {section} file {path.name}: not a rectangular CSV ({first.strip()})") from None
    cols = arr.dtype.names or ()
    for need in ("t", *names):
        if need not in cols:
            raise ScenarioError(f"{where(src)}: {section} file {path.name} lacks the column '{need}' "
                                f"(it has: {', '.join(cols) or 'no header'})")
    try:
        return SampledReference(np.atleast_1d(arr["t"]), {n: np.atleast_1d(arr[n]) for n in names},
                                {n: np.atleast_1d(arr[f"{n}_dot"]) for n in names if f"{n}_dot" in cols},
                                where=f"{where(src)}: {section} file {path.name}")
    except NhcodegenError as exc:
        raise ScenarioError(str(exc)) from None


def _expressions(spec: dict, names, section: str, src: str) -> ExpressionReference:
    from nhcodegen.runtime.simulation.expression import CONSTANTS  # (casadi: not at import time)

    check_keys(spec, {"kind", "constants", *names}, section, where(src))
    consts = spec.get("constants", {})
    if not isinstance(consts, dict):
        raise ScenarioError(f"{where(src)}: key '{section}.constants' must be a table of name = number")
    for k in consts:
        if not str(k).isidentifier() or k in names or k == "t" or k in CONSTANTS:
            why = ("is an input" if k in names else "is time" if k == "t" else "is a constant already" if k in CONSTANTS
                   else "is not an identifier")
            raise ScenarioError(f"{where(src)}: key '{section}.constants.{k}' is not a usable name (it {why})")
    constants = {k: number(v, f"{section}.constants.{k}", where(src)) for k, v in consts.items()}
    missing = [n for n in names if n not in spec]
    if missing:
        raise ScenarioError(f"{where(src)}: missing key '{section}.{missing[0]}' (an expression of t)")
    return ExpressionReference({n: spec[n] for n in names}, constants, where=f"{where(src)}: {section}")


def _paper(spec: dict, names, src: str) -> ExpressionReference:
    check_keys(spec, {"kind", "radius"}, "reference", where(src))
    data = loads(shipped_reference("paper").read_text())
    gives = tuple(k for k in data if k not in ("kind", "constants"))
    if tuple(names) != gives:
        raise ScenarioError(f"{where(src)}: the paper's reference gives ({', '.join(gives)}), the controller takes "
                            f"({', '.join(names)}): give a [reference] table")
    consts = dict(data["constants"])
    if "radius" in spec:
        consts["radius"] = number(spec["radius"], "reference.radius", where(src), positive=True)
    return ExpressionReference({n: data[n] for n in names}, consts, where="paper reference")


def reference_from_toml(spec, mod, src: str, base: Path | None):
    """The reference of the [reference] table ``spec`` (None: the paper's) for the controller module ``mod``."""
    names = tuple(mod.REF_NAMES[: len(mod.REF_NAMES) // 2])
    if spec is None:
        return _paper({}, names, src)
    if not isinstance(spec, dict):
        raise ScenarioError(f"{where(src)}: [reference] must be a table")
    kind = spec.get("kind", "paper")
    if kind not in REFERENCE_KINDS:
        raise ScenarioError(f"{where(src)}: key 'reference.kind' must be one of {', '.join(REFERENCE_KINDS)}, got {kind!r}")
    if kind == "paper":
        return _paper(spec, names, src)
    if kind == "constant":
        check_keys(spec, {"kind", *names}, "reference", where(src))
        return ConstantReference({n: number(spec.get(n, 0.0), f"reference.{n}", where(src)) for n in names})
    if kind == "expression":
        return _expressions(spec, names, "reference", src)
    if kind == "sampled":
        check_keys(spec, {"kind", "file"}, "reference", where(src))
        return _sampled(spec, names, "reference", src, base)
    return _waypoints(spec, mod, src)


def _waypoints(spec: dict, mod, src: str):
    from nhcodegen.runtime.simulation.path_reference import PathReference

    check_keys(spec, {"kind", "points", "v_max", "a_max", "a_lat_max", "smoothing"}, "reference", where(src))
    if not getattr(mod, "REF_UNICYCLE", False):
        raise ScenarioError(f"{where(src)}: key 'reference.kind': a waypoint reference drives a reference robot with "
                            f"unicycle kinematics in a declared pose; controller '{getattr(mod, 'CONTROLLER', '?')}' "
                            "declares none (KinematicController(pose=...))")
    pts = spec.get("points")
    if not isinstance(pts, list) or len(pts) < 2 or not all(isinstance(p, list) and len(p) == 2 for p in pts):
        raise ScenarioError(f"{where(src)}: key 'reference.points' must be a list of at least 2 points [x, y]")
    P = np.array([[number(c, f"reference.points[{i}]", where(src)) for c in p] for i, p in enumerate(pts)])
    lim = {k: number(spec.get(k, d), f"reference.{k}", where(src), positive=True)
           for k, d in (("v_max", 0.4), ("a_max", 0.2), ("a_lat_max", 0.3), ("smoothing", 0.03))}
    length = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    needed = length / PATH_SPACING + 2 * len(P)
    if not needed <= MAX_PATH_POINTS:
        raise ScenarioError(f"{where(src)}: key 'reference.points': the polyline is {length:.6g} m long, "
                            f"{needed:.3g} points at {PATH_SPACING} m, more than the budget of {MAX_PATH_POINTS}")
    dense = _densify(P)
    try:
        ref = PathReference(dense, lim["v_max"], lim["a_max"], lim["a_lat_max"], smoothing=lim["smoothing"])
    except NhcodegenError as exc:
        raise ScenarioError(f"{where(src)}: key 'reference.points': {exc}") from None
    ref.names = tuple(mod.REF_NAMES[:2])
    return ref


def _densify(P: np.ndarray, spacing: float = PATH_SPACING) -> np.ndarray:
    """The polyline through the waypoints, resampled every ``spacing`` m (the smoother needs >= 6 points)."""
    out = [P[0]]
    for a, b in itertools.pairwise(P):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out.extend(a + (b - a) * s for s in np.linspace(0, 1, n + 1)[1:])
    return np.array(out)


def inputs_from_toml(spec, mod, src: str, base: Path | None):
    """The inputs of the [inputs] table ``spec`` for the plant module ``mod`` (a robot without a controller)."""
    names = tuple(mod.TAU_NAMES)
    if not isinstance(spec, dict):
        raise ScenarioError(f"{where(src)}: '{mod.ROBOT}' has no controller: give an [inputs] table "
                            f"(kind = {' | '.join(INPUT_KINDS)}) with {', '.join(names)}")
    kind = spec.get("kind", "constant")
    if kind not in INPUT_KINDS:
        raise ScenarioError(f"{where(src)}: key 'inputs.kind' must be one of {', '.join(INPUT_KINDS)}, got {kind!r}")
    if kind == "constant":
        check_keys(spec, {"kind", *names}, "inputs", where(src))
        return ConstantReference({n: number(spec.get(n, 0.0), f"inputs.{n}", where(src)) for n in names})
    if kind == "expression":
        return _expressions(spec, names, "inputs", src)
    check_keys(spec, {"kind", "file"}, "inputs", where(src))
    return _sampled(spec, names, "inputs", src, base)
