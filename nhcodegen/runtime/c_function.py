"""One generated C function called through ctypes, with the checks of its arguments (shapes, finite
steps, counts) that the C backend's loops share: the fallback of the compiled extension."""

from __future__ import annotations

import ctypes
import math

import numpy as np

from nhcodegen.errors import InputError

DOUBLE_P = ctypes.POINTER(ctypes.c_double)
MAX_STEPS = 10**9  # the most RK4 steps one call of the C loops takes (simulate's own budget is lower)


def check_step(value, fname: str) -> float:
    """``dt`` as a positive finite float, or InputError naming the argument of ``fname``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{fname}: argument 'dt' must be a number, got {value!r}")
    dt = float(value)
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"{fname}: argument 'dt' = {dt!r} must be a positive finite number (s)")
    return dt


def check_count(value, name: str, fname: str, low: int = 0, high: int = MAX_STEPS) -> int:
    """``value`` as an int in [low, high], or InputError naming the argument of ``fname`` (a count that
    reaches C is checked here and again in C, where a bad one returns an error code)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InputError(f"{fname}: argument '{name}' must be an integer, got {value!r}")
    if not low <= int(value) <= high:
        raise InputError(f"{fname}: argument '{name}' = {int(value)} must be in [{low}, {high}]")
    return int(value)


def check_rows(a, rows: int, cols: int, fname: str, name: str) -> np.ndarray:
    """``a`` as a C-contiguous float64 array of exactly rows x cols entries (shape (rows, cols)), or
    InputError naming the argument: no reshape of a wrong size reaches a C loop."""
    try:
        arr = np.ascontiguousarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{fname}: argument '{name}' must be real numbers") from None
    if arr.size != rows * cols:
        raise InputError(f"{fname}: argument '{name}' has {arr.size} entries, expected {rows} x {cols} = {rows * cols}")
    return arr.reshape(rows, cols)


def checked_arg(a, size: int, fname: str, gname: str) -> np.ndarray:
    """``a`` as float64 of shape (size,) or (N, size), or InputError in the words of the generated
    module and the extension (the same bad-value rules on every call interface)."""
    want = f"expected real numbers of shape ({size},) or (N, {size})"
    if a is None or isinstance(a, str | bytes):
        raise InputError(f"{fname}: argument '{gname}' is {'None' if a is None else 'a string'}, {want}")
    try:
        arr = np.asarray(a)
    except (ValueError, TypeError):
        raise InputError(f"{fname}: argument '{gname}' is not an array of numbers (ragged?), {want}") from None
    if arr.dtype.kind == "c":
        raise InputError(f"{fname}: argument '{gname}' has complex entries, {want}")
    if arr.dtype.kind not in "biuf":
        raise InputError(f"{fname}: argument '{gname}' has entries of type {arr.dtype}, {want}")
    if arr.ndim == 0:
        raise InputError(f"{fname}: argument '{gname}' is a scalar, {want}")
    if arr.ndim > 2 or arr.shape[-1] != size:
        raise InputError(f"{fname}: argument '{gname}' has shape {arr.shape}, {want}")
    return arr.astype(np.float64, copy=False)


class CFunction:
    """A generated C function with the Python backend's calling convention (scalar or batch)."""

    def __init__(self, lib: ctypes.CDLL, prefix: str, name: str, groups, shape) -> None:
        self.name = name
        self.groups = tuple(groups)
        self.shape = tuple(shape)
        self.size = int(np.prod(shape))
        self._f = getattr(lib, f"{prefix}_{name}")
        self._f.restype = ctypes.c_int
        self._f.argtypes = [DOUBLE_P] * (len(self.groups) + 1)
        self._fb = getattr(lib, f"{prefix}_{name}_batch")
        self._fb.restype = ctypes.c_int
        self._fb.argtypes = [ctypes.c_long] + [DOUBLE_P, ctypes.c_long] * len(self.groups) + [DOUBLE_P]
        self._fs = getattr(lib, f"{prefix}_{name}_sum")
        self._fs.restype = ctypes.c_int
        self._fs.argtypes = self._fb.argtypes
        self.__doc__ = f"C backend of {name}; arguments {', '.join(g for g, _ in self.groups)}"

    def _prepare(self, args):
        if len(args) != len(self.groups):
            raise TypeError(f"{self.name}() takes {len(self.groups)} arguments ({len(args)} given)")
        arrs = []
        n = None
        for a, (g, size) in zip(args, self.groups, strict=True):
            a = np.ascontiguousarray(checked_arg(a, size, self.name, g))
            if a.ndim == 2:
                if n is None:
                    n = a.shape[0]
                elif a.shape[0] != n:
                    raise InputError(f"{self.name}: argument '{g}' has {a.shape[0]} rows, expected {n} like the other "
                                     "batch arguments")
            arrs.append(a)
        return arrs, n

    def _strided(self, arrs, n):
        cargs: list = [n]
        for a, (_, size) in zip(arrs, self.groups, strict=True):
            cargs += [a.ctypes.data_as(DOUBLE_P), size if a.ndim == 2 else 0]
        return cargs

    def sum(self, *args) -> np.ndarray:
        """The sum over the rows of the (N, n) arguments, computed in C (e.g. the force of N obstacles)."""
        arrs, n = self._prepare(args)
        out = np.empty(self.size)
        self._fs(*self._strided(arrs, 1 if n is None else n), out.ctypes.data_as(DOUBLE_P))
        return out.reshape(self._shape())

    def __call__(self, *args):
        arrs, n = self._prepare(args)
        if n is None:
            out = np.empty(self.size)
            self._f(*[a.ctypes.data_as(DOUBLE_P) for a in arrs], out.ctypes.data_as(DOUBLE_P))
            return out.reshape(self._shape())
        out = np.empty((n, self.size))
        self._fb(*self._strided(arrs, n), out.ctypes.data_as(DOUBLE_P))
        return out.reshape((n, *self._shape()))

    def lists(self, *args) -> list:
        """Lists of floats in, a flat list out (row-major), like the extension's and the Python backend's."""
        return self(*args).ravel().tolist()

    def _shape(self):
        rows, cols = self.shape
        return (rows,) if cols == 1 else (rows, cols)
