"""The scenario files: the shipped scenarios and references (nhcodegen/scenarios/), and TOML read once
per process with one-line errors."""

from __future__ import annotations

import pickle
import tomllib
from functools import lru_cache
from importlib import resources
from pathlib import Path

from nhcodegen.errors import ScenarioError
from nhcodegen.runtime.simulation.scenario import where


@lru_cache(maxsize=1)
def _shipped() -> tuple[tuple[str, Path], ...]:
    folder = resources.files("nhcodegen") / "scenarios"
    return tuple(sorted((Path(str(p)).stem, Path(str(p))) for p in folder.iterdir() if str(p).endswith(".toml")))


def shipped_scenarios() -> dict[str, Path]:
    """The shipped scenario files, name -> path (the package's folder, listed once per process: every
    simulate() call of a shipped name looks it up)."""
    return dict(_shipped())


def shipped_reference(name: str) -> Path:
    """The path of the shipped reference ``name`` (nhcodegen/scenarios/references/<name>.toml)."""
    return Path(str(resources.files("nhcodegen") / "scenarios" / "references" / f"{name}.toml"))


@lru_cache(maxsize=64)
def _parsed(text: str) -> bytes:
    return pickle.dumps(tomllib.loads(text))


def loads(text: str) -> dict:
    """tomllib.loads, parsed once per process and text (a fresh copy each call: parsing costs more than a
    copy, and a scenario is loaded on every simulate() call)."""
    return pickle.loads(_parsed(text))


def read_toml(scenario) -> tuple[dict, Path]:
    """The parsed TOML of a shipped scenario name or a path, with one-line errors."""
    text = str(scenario)
    shipped = shipped_scenarios()
    path = shipped[text] if text in shipped else Path(text)
    if not path.is_file():
        names = ", ".join(sorted(shipped))
        raise ScenarioError(f"scenario '{text}': no such file, and no shipped scenario of that name (shipped: {names})")
    try:
        return loads(path.read_text()), path
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where(path.name)}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{where(path.name)}: cannot read the file ({exc.__class__.__name__}: {exc})") from None
    except RecursionError:
        raise ScenarioError(f"{where(path.name)}: not valid TOML: nested too deeply (arrays or tables within "
                            "hundreds of others)") from None
    except ValueError as exc:  # e.g. an integer literal of more digits than Python converts
        raise ScenarioError(f"{where(path.name)}: not valid TOML: {exc}") from None
