"""EN 12464-1 lighting requirements: the built-in table and user requirement files (TOML).

A requirement file holds one table per task, keyed by its EN 12464-1 reference number::

    [tasks."34.2"]
    name = "Office - General tasks"
    E_m_r = 500         # required maintained illuminance on the task area [lx]
    E_m_m = 1000        # modified maintained illuminance [lx]
    U_o = 0.60          # minimum uniformity E_min / E_avg on the task area [1]
    E_z = 150           # maintained cylindrical illuminance [lx]
    E_m_wall = 150      # maintained average illuminance on walls [lx]
    E_m_ceiling = 100   # maintained average illuminance on ceilings [lx]

Every field is required. The built-in table (``requirements.toml`` beside this module) holds exactly the rows
that the seed thesis quotes from EN 12464-1:2021 (Table 2.2): 34.2, 9.1 and 19.6.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from os import PathLike
from pathlib import Path
from typing import Any

from kido_warp.errors import KidoError, ParseError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser as the tomli package
    import tomli as tomllib

LIMIT_FIELDS = ("E_m_r", "E_m_m", "U_o", "E_z", "E_m_wall", "E_m_ceiling")
"""Numeric fields of a requirement, in the column order of EN 12464-1's tables."""

BUILTIN_FILE = "requirements.toml"


@dataclass(frozen=True)
class Requirement:
    """The EN 12464-1 requirement of one task (maintained values).

    Attributes:
        ref: Reference number, e.g. "34.2".
        name: Type of task, e.g. "Office - General tasks".
        E_m_r: Required maintained illuminance on the task area [lx] (its average must reach it).
        E_m_m: Modified maintained illuminance [lx], ≥ ``E_m_r`` (needed only in special circumstances).
        U_o: Minimum illuminance uniformity E_min / E_avg on the task area [1].
        E_z: Maintained cylindrical illuminance [lx].
        E_m_wall: Maintained average illuminance on walls [lx].
        E_m_ceiling: Maintained average illuminance on ceilings [lx].
    """

    ref: str
    name: str
    E_m_r: float
    E_m_m: float
    U_o: float
    E_z: float
    E_m_wall: float
    E_m_ceiling: float


@cache
def _builtin() -> dict[str, Requirement]:
    source = resources.files("kido_warp.evaluate").joinpath(BUILTIN_FILE)
    return _parse(source.read_text(encoding="utf-8"), str(source))


def builtin_requirements() -> dict[str, Requirement]:
    """The built-in EN 12464-1:2021 rows (those quoted in the seed thesis), keyed by reference number."""
    return dict(_builtin())


def load_requirements(path: str | PathLike[str], base: Mapping[str, Requirement] | None = None
                      ) -> dict[str, Requirement]:
    """Read a user requirement file and merge it over ``base``.

    Args:
        path: TOML file with ``[tasks."<ref>"]`` tables (module docstring).
        base: Table to extend; None means the built-in one. A task in the file replaces one of the same ref.

    Returns:
        A new table, keyed by reference number.

    Raises:
        ParseError: The file cannot be read, is not TOML, or a task misses a field or has a wrong value.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        reason = error.strerror if isinstance(error, OSError) else "not UTF-8 text"
        raise ParseError(path, None, f"cannot read the requirement file: {reason}") from None
    merged = dict(builtin_requirements() if base is None else base)
    merged.update(_parse(text, path))
    return merged


def find_requirement(ref: str, table: Mapping[str, Requirement]) -> Requirement:
    """The requirement of task ``ref``; a KidoError listing the known references if there is none."""
    try:
        return table[ref]
    except KeyError:
        known = ", ".join(sorted(table, key=_ref_order))
        raise KidoError(f"unknown EN 12464-1 task reference {ref!r} (known: {known}; "
                        "add others with a requirement file)") from None


def _ref_order(ref: str) -> tuple[Any, ...]:
    return tuple((0, int(p)) if p.isdigit() else (1, p) for p in ref.split("."))


def _parse(text: str, path: str | PathLike[str]) -> dict[str, Requirement]:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        message = str(error)
        found = re.search(r"\s*\(at line (\d+), column \d+\)$", message)
        line = int(found.group(1)) if found else None
        raise ParseError(path, line, (message[: found.start()] if found else message)) from None
    lines = _Lines(text)
    extra = sorted(set(data) - {"tasks"})
    if extra:
        raise ParseError(path, None, f"unknown top-level key {extra[0]!r} (expected tables [tasks.\"<ref>\"])")
    tasks = data.get("tasks")
    if not isinstance(tasks, dict) or not tasks:
        raise ParseError(path, None, 'no tasks: expected tables [tasks."<ref>"] with the fields name, '
                         + ", ".join(LIMIT_FIELDS))
    return {str(ref): _requirement(str(ref), fields, path, lines) for ref, fields in tasks.items()}


def _requirement(ref: str, fields: Any, path: str | PathLike[str], lines: _Lines) -> Requirement:
    if not isinstance(fields, dict):
        raise ParseError(path, lines.of(ref), f"task {ref!r} must be a table [tasks.\"{ref}\"]")
    expected = ("name", *LIMIT_FIELDS)
    for key in fields:
        if key not in expected:
            raise ParseError(path, lines.of(ref, key), f"task {ref}: unknown field {key!r} "
                             f"(expected {', '.join(expected)})")
    missing = [key for key in expected if key not in fields]
    if missing:
        raise ParseError(path, lines.of(ref), f"task {ref}: missing field{'s' if len(missing) > 1 else ''} "
                         + ", ".join(missing))
    if not isinstance(fields["name"], str):
        raise ParseError(path, lines.of(ref, "name"), f"task {ref}: name must be a string")
    problem = limit_problem(fields)
    if problem is not None:
        key, message = problem
        raise ParseError(path, lines.of(ref, key), f"task {ref}: {message}")
    return Requirement(ref=ref, name=fields["name"], **{key: float(fields[key]) for key in LIMIT_FIELDS})


def limit_problem(limits: Mapping[str, Any]) -> tuple[str, str] | None:
    """The first rule that the limits (``LIMIT_FIELDS`` → value) break, as (field, message), or None.

    The rules of requirement files and of edits in ``kido view``: every limit a finite number ≥ 0 [lx, or 1
    for U_o], U_o ≤ 1, and 0 < E_m_r ≤ E_m_m.
    """
    for key in LIMIT_FIELDS:
        value = limits[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
            return key, f"{key} must be a number ≥ 0, got {value!r}"
    if limits["U_o"] > 1:
        return "U_o", f"U_o must lie in [0, 1], got {limits['U_o']}"
    if not 0 < limits["E_m_r"] <= limits["E_m_m"]:
        return "E_m_m", (f"need 0 < E_m_r ≤ E_m_m, got E_m_r {limits['E_m_r']:g} and E_m_m "
                         f"{limits['E_m_m']:g} lx")
    return None


class _Lines:
    """Finds the 1-based line of a task's table header, or of a key inside it, for error messages."""

    _HEADER = re.compile(r"""^\s*\[\s*tasks\s*\.\s*(?:"([^"]*)"|'([^']*)'|([A-Za-z0-9_-]+))\s*\]""")
    _KEY = re.compile(r"""^\s*"?([A-Za-z0-9_-]+)"?\s*=""")

    def __init__(self, text: str) -> None:
        self._lines = text.splitlines()

    def of(self, ref: str, key: str | None = None) -> int | None:
        table = None
        for number, line in enumerate(self._lines, start=1):
            header = self._HEADER.match(line)
            if header:
                table = next(g for g in header.groups() if g is not None)
                if table == ref and key is None:
                    return number
            elif line.lstrip().startswith("["):
                table = None
            elif table == ref and key is not None:
                found = self._KEY.match(line)
                if found and found.group(1) == key:
                    return number
        return None
