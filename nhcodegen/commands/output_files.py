"""Output folders of the commands, and the writers of what goes in them that the results do not write
themselves (``write_path``: a planned path as CSV).

``check_output(out)`` runs before any work: the folder must be creatable and writable, must not be
an existing file, and may already exist only when it is empty or was written by nhcodegen before
(it then holds the marker file ``.nhcodegen-output``). ``staged_output(out)`` gives a temporary folder
beside it; when the block finishes, the old folder is replaced by the new one in one rename, so a
failed run leaves the previous results untouched and a reused folder never mixes old and new files.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from nhcodegen.errors import NhcodegenError

MARKER = ".nhcodegen-output"


class OutputError(NhcodegenError):
    """An --out folder that cannot be written, or that holds files nhcodegen did not write."""


def default_output(name, suffix: str = "") -> Path:
    """``results/<name><suffix>``, the default --out of a scenario: its ``name`` must be one plain folder
    name (letters, digits, '.', '-', '_'; not '.' or '..'), so a shared scenario cannot direct the
    output elsewhere; OutputError otherwise (--out chooses any folder)."""
    text = str(name)
    if not re.fullmatch(r"[A-Za-z0-9_.\-]{1,100}", text) or set(text) == {"."}:
        raise OutputError(f"key 'name' = {text!r} cannot name the default output folder results/<name>{suffix}: use "
                          "letters, digits, '.', '-' and '_' (at most 100), or pass --out")
    return Path("results") / f"{text}{suffix}"


NAME_MAX = 255  # bytes in one file name (POSIX file systems)
# the last name of --out leaves room for what nhcodegen writes beside it: ".<name>.nhcodegen-old-<pid>",
# ".<name>.nhcodegen-XXXXXXXX" (staging), "<name>.partial" (a sweep's progress)
OUT_NAME_MAX = NAME_MAX - 40


def check_name_lengths(out: Path, what: str = "--out") -> None:
    """An OutputError when a name of ``out`` is longer than the file system allows, or its last name leaves
    no room for the folders nhcodegen writes beside it (OUT_NAME_MAX)."""
    too_long = [p for p in out.parts if len(os.fsencode(p)) > NAME_MAX]
    if too_long:
        raise OutputError(f"{what}: the name {too_long[0][:40]!r}... is longer than {NAME_MAX} bytes")
    if len(os.fsencode(out.name)) > OUT_NAME_MAX:
        raise OutputError(f"{what}: the name {out.name[:40]!r}... is longer than {OUT_NAME_MAX} bytes (nhcodegen "
                          f"writes its staging and progress folders beside it under longer names)")


def absolute_output(out, what: str = "--out") -> Path:
    """``out`` expanded (~) and made absolute, its names checked (check_name_lengths); OutputError else."""
    try:
        path = Path(out).expanduser().absolute()
    except RuntimeError as exc:  # ~nosuchuser
        raise OutputError(f"{what} {out}: {exc}") from None
    check_name_lengths(path, what)
    return path


def not_a_file(out, what: str = "--out") -> Path:
    """``out`` made absolute (absolute_output), or an OutputError when it, or the nearest of its parents
    that exists, is a file (no folder can be made there)."""
    path = absolute_output(out, what)
    if path.exists() and not path.is_dir() and not path.is_symlink():
        raise OutputError(f"{what} {path} is an existing file, not a folder")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise OutputError(f"{what} {path}: {parent} is a file, so no folder can be made under it")
    return path


def check_output(out) -> Path:
    """The absolute output folder, or an OutputError naming what is wrong with it."""
    if out is None or str(out).strip() == "":
        raise OutputError("--out is empty: name a folder for the results")
    out = absolute_output(out)
    if out.is_symlink():
        raise OutputError(f"--out {out} is a symbolic link; name the folder itself (nhcodegen replaces --out whole)")
    not_a_file(out)
    if out.is_dir() and os.path.ismount(out):
        raise OutputError(f"--out {out} is a mount point: nhcodegen replaces --out whole, by renames; name a folder "
                          "inside it")
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).exists():
        raise OutputError(f"--out {out} is not empty and was not written by nhcodegen; choose a new or empty folder")
    if out.is_dir() and (out / MARKER).is_file():
        foreign = _foreign_files(out)
        if foreign:
            raise OutputError(f"--out {out} holds {foreign[0]!r}, which nhcodegen did not write ({len(foreign)} such "
                              "file(s)); move them away: the next run replaces the folder whole")
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--out {out}: cannot create {parent} ({exc.strerror or exc})") from None
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"--out {out}: the folder {parent} is not writable")
    try:  # some file systems (/proc, read-only mounts) pass access() and still refuse
        probe = Path(tempfile.mkdtemp(prefix=".nhcodegen-probe-", dir=parent))
        probe.rmdir()
    except OSError as exc:
        raise OutputError(f"--out {out}: cannot write in {parent} ({exc.strerror or exc})") from None
    return out


def _foreign_files(out: Path) -> list[str]:
    """Files under ``out`` that its marker does not list (a marker written before the list: none)."""
    try:
        lines = (out / MARKER).read_text(errors="replace").splitlines()
    except OSError:
        return []
    listed = {ln[len("file: "):] for ln in lines if ln.startswith("file: ")}
    if not listed:
        return []
    return [h for h in _files_under(out) if h not in listed and h != MARKER]


def _files_under(folder: Path) -> list[str]:
    """Every file (or link) under ``folder``, as sorted paths relative to it."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() or p.is_symlink())


@contextmanager
def staged_output(out):
    """A temporary folder beside ``out`` to write into; it replaces ``out`` only when the block finishes
    without an error, so a failure leaves no partial output and the old results stay as they were."""
    out = check_output(out)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.nhcodegen-", dir=out.parent))
    try:
        yield tmp
        install(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def install(folder, out) -> None:
    """Mark ``folder`` (beside ``out``, on the same file system) as nhcodegen's and put it in the place of
    ``out`` by renames; the previous ``out``, if any, is removed only once the new one is in place."""
    folder, out = Path(folder), Path(out)
    (folder / MARKER).write_text("written by nhcodegen; the whole folder is replaced by the next run\n"
                                 + "".join(f"file: {w}\n" for w in _files_under(folder)))
    folder.chmod(0o755)
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.nhcodegen-old-{os.getpid()}")
        try:
            os.replace(out, old)
        except OSError as exc:
            raise OutputError(f"--out {out}: cannot move the previous results aside to replace them "
                              f"({exc.strerror or exc}); nothing was changed") from None
    try:
        os.replace(folder, out)
    except OSError as exc:
        if old is not None:
            os.replace(old, out)
        raise OutputError(f"--out {out}: cannot put the new results in place ({exc.strerror or exc}); the previous "
                          "ones are as they were") from None
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_path(path_arr, dest: Path) -> Path:
    """Write an (N, 2) path as a CSV with the header x,y to ``dest``; returns ``dest``."""
    np.savetxt(dest, path_arr, delimiter=",", header="x,y", comments="", fmt="%.10g")
    return dest
