"""What is there to run: the generated robots (their controllers and parameters) and the shipped
scenarios (their one-line descriptions), for ``nhcodegen list``."""

from __future__ import annotations

import tomllib
from pathlib import Path

from nhcodegen.runtime.generated_modules import generated_module
from nhcodegen.runtime.simulation.scenario_files import read_toml, shipped_scenarios


def generated_modules() -> list[str]:
    """The names of every generated module (robots and their controllers, and plain modules)."""
    from nhcodegen.runtime.generated_modules import generated_package

    names = set()
    for folder in generated_package().__path__:
        names |= {p.parent.name for p in Path(folder).glob("*/__init__.py")}
    return sorted(names)


def _scenario_line(path: Path) -> str:
    """A scenario's ``description``, else its first comment line."""
    try:
        data, _ = read_toml(path)
    except Exception:  # a broken file is still listed
        return "(unreadable)"
    if isinstance(data.get("description"), str):
        return data["description"]
    words: list[str] = []
    for line in path.read_text().splitlines():  # the first comment paragraph
        if line.startswith("#") and line.lstrip("# ").strip():
            words.append(line.lstrip("# ").strip())
        elif words:
            break
    text = " ".join(words)
    return text if len(text) <= 110 else text[:107].rsplit(" ", 1)[0] + " ..."


def listing() -> str:
    """The text of `nhcodegen list`: the generated robots with their controllers and parameters, and the
    shipped scenarios with their descriptions."""
    lines = ["Robots (generated/):"]
    robots: dict[str, list] = {}
    for name in generated_modules():
        mod = generated_module(name)
        if not hasattr(mod, "ROBOT_NAME"):
            lines.append(f"  {name:<22} {mod.__doc__.strip().splitlines()[2] if mod.__doc__ else ''}".rstrip())
            continue
        robots.setdefault(mod.ROBOT_NAME, []).append(mod)
    for robot, mods in sorted(robots.items()):
        base = next((m for m in mods if m.ROBOT == robot), mods[0])
        unknown = ", ".join(base.UNKNOWN_NAMES) or "none"
        known = ", ".join(n for n in base.PHYSICAL_NAMES if n not in base.UNKNOWN_NAMES) or "none"
        lines.append(f"  {robot:<22} unknown: {unknown}; known: {known}")
        ctl = dict(base.CONTROLLERS)
        if not ctl:
            lines.append(f"  {'':<22} plant only (no controller)")
        for c, module in ctl.items():
            m = generated_module(module)
            gains = ", ".join(n for n in m.DESIGN_NAMES if n not in m.PHYSICAL_NAMES)
            lines.append(f"  {'':<22} controller {c!r} (module {module}): gains {gains}")
    lines.append("")
    lines.append("Scenarios (nhcodegen/scenarios/):")
    for name, path in sorted(shipped_scenarios().items()):
        try:
            data = tomllib.loads(path.read_text())
        except (tomllib.TOMLDecodeError, OSError):
            data = {}
        what = "plan" if data.get("kind") == "plan" else data.get("robot", "?") + (
            f"/{data['controller']}" if data.get("controller") else "")
        lines.append(f"  {name:<26} {what:<24} {_scenario_line(path)}")
    return "\n".join(lines)
