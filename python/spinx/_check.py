"""Argument checks of the public functions, made before any request is built.

Each check names the function and the argument: a ``TypeError`` for a value of the wrong
type (no string is taken for a number, no number for a flag), a ``ValueError`` for a value
out of range. The names checked against (axis keys, methods, presets) come from the native
module, whose Rust holds their one definition.
"""

from __future__ import annotations

import math
import numbers
import os
from typing import Any, Mapping, Optional, Sequence

from . import _native


def _kind(x: Any) -> str:
    return type(x).__name__


def number(fn: str, name: str, x: Any, *, lo: float = -math.inf, hi: float = math.inf,
           positive: bool = False, unit: str = "") -> float:
    """A finite real number (int or float, numpy's included; never a bool or a string)."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise TypeError(f"{fn}: {name} must be a number, not {_kind(x)} ({x!r})")
    v = float(x)
    u = f" {unit}" if unit else ""
    if not math.isfinite(v):
        raise ValueError(f"{fn}: {name} must be finite, got {v}")
    if positive and v <= 0.0:
        raise ValueError(f"{fn}: {name} must be positive, got {v}{u}")
    if not lo <= v <= hi:
        raise ValueError(f"{fn}: {name} must lie within {lo} to {hi}{u}, got {v}{u}")
    return v


def integer(fn: str, name: str, x: Any, *, lo: int = 1, hi: Optional[int] = None) -> int:
    """A whole number (int or numpy integer; never a bool, a float or a string)."""
    if isinstance(x, bool) or not isinstance(x, numbers.Integral):
        raise TypeError(f"{fn}: {name} must be an int, not {_kind(x)} ({x!r})")
    v = int(x)
    if v < lo or (hi is not None and v > hi):
        top = "" if hi is None else f" and at most {hi}"
        raise ValueError(f"{fn}: {name} must be at least {lo}{top}, got {v}")
    return v


def optional_integer(fn: str, name: str, x: Any, **kw: Any) -> Optional[int]:
    return None if x is None else integer(fn, name, x, **kw)


def flag(fn: str, name: str, x: Any) -> bool:
    if not isinstance(x, bool):
        raise TypeError(f"{fn}: {name} must be True or False, not {_kind(x)} ({x!r})")
    return x


def text(fn: str, name: str, x: Any, choices: Optional[Sequence[str]] = None) -> str:
    if not isinstance(x, str):
        raise TypeError(f"{fn}: {name} must be a str, not {_kind(x)} ({x!r})")
    if choices is not None and x.lower() not in [c.lower() for c in choices]:
        raise ValueError(f"{fn}: {name} = {x!r}: expected one of {', '.join(choices)}")
    return x


def optional_text(fn: str, name: str, x: Any, choices: Optional[Sequence[str]] = None) -> Optional[str]:
    return None if x is None else text(fn, name, x, choices)


def path(fn: str, name: str, x: Any) -> str:
    if not isinstance(x, (str, os.PathLike)):
        raise TypeError(f"{fn}: {name} must be a path (str or os.PathLike), not {_kind(x)} ({x!r})")
    p = os.fspath(x)
    if not isinstance(p, str):
        raise TypeError(f"{fn}: {name} must be a text path, not {_kind(p)}")
    if p == "":
        raise ValueError(f"{fn}: {name} is an empty path")
    return p


def optional_path(fn: str, name: str, x: Any) -> Optional[str]:
    return None if x is None else path(fn, name, x)


def method(fn: str, name: str, x: Any) -> str:
    """A blending method, read as Rust reads it (any case, the thesis' labels too)."""
    m = text(fn, name, x)
    if _native.method_name(m) is None:
        raise ValueError(f"{fn}: {name} = {m!r}: unknown blending method; expected one of {', '.join(_native.METHODS)}")
    return m


def _walk(fn: str, where: str, x: Any) -> None:
    """A dict scenario's values: what TOML can hold, every number finite, named by path."""
    if isinstance(x, Mapping):
        for k, v in x.items():
            if not isinstance(k, str):
                raise TypeError(f"{fn}: scenario field {where + '.' if where else ''}{k!r}: a key must be a str, not {_kind(k)}")
            _walk(fn, f"{where}.{k}" if where else k, v)
    elif isinstance(x, (list, tuple)):
        for i, v in enumerate(x):
            _walk(fn, f"{where}[{i}]", v)
    elif isinstance(x, bool) or isinstance(x, str):
        pass
    elif isinstance(x, numbers.Real):
        if not math.isfinite(float(x)):
            raise ValueError(f"{fn}: scenario field `{where}`: must be finite, got {float(x)}")
    elif x is None:
        raise TypeError(f"{fn}: scenario field `{where}`: None has no TOML value (leave the field out)")
    else:
        raise TypeError(f"{fn}: scenario field `{where}`: {_kind(x)} is not a TOML value")


def scenario(fn: str, name: str, x: Any) -> None:
    """A scenario: a path to a TOML file, or a dict of its sections."""
    if isinstance(x, Mapping):
        _walk(fn, "", x)
    elif isinstance(x, (str, os.PathLike)):
        path(fn, name, x)
    else:
        raise TypeError(
            f"{fn}: {name} must be a path to a TOML file or a dict of its sections, not {_kind(x)}"
        )


def scenarios(fn: str, name: str, x: Any) -> list:
    """One scenario or a non-empty list of them."""
    if isinstance(x, (list, tuple)):
        if not x:
            raise ValueError(f"{fn}: {name} is an empty list: give at least one scenario")
        for i, s in enumerate(x):
            scenario(fn, f"{name}[{i}]", s)
        return list(x)
    scenario(fn, name, x)
    return [x]


def shard(fn: str, name: str, x: Any) -> Optional[str]:
    if x is None:
        return None
    s = text(fn, name, x).strip()
    if s.lower() == "auto":
        return s
    k, sep, n = s.partition("/")
    try:
        k_i, n_i = int(k), int(n)
    except ValueError:
        raise ValueError(f"{fn}: {name} = {x!r}: expected 'K/N' (such as '3/8') or 'auto'") from None
    if not sep or not 1 <= k_i <= n_i:
        raise ValueError(f"{fn}: {name} = {x!r}: expected 'K/N' with 1 <= K <= N, or 'auto'")
    return s


def axis_key(fn: str, name: str, x: Any) -> str:
    key = text(fn, name, x)
    if key not in _native.AXIS_KEYS:
        raise ValueError(f"{fn}: {name} = {key!r} is not a scenario key; one of {', '.join(_native.AXIS_KEYS)}")
    return key
