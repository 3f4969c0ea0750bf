"""Inputs of ``logcheck compare``: groups of logs per cable, from a manifest or ``--group`` options.

Manifest formats
----------------
CSV (header row required; ``#`` lines are comments)::

    path,cable,density_g_cm3,length_m,cross_section_m2,notes
    flights/pe_01.bin,PE,0.92,30,,new spool
    flights/pvc_01.bin,PVC,1.38,30,,

TOML (one ``[[log]]`` table per log; an optional top-level ``baseline``)::

    baseline = "PE"
    [[log]]
    path = "flights/pe_01.bin"
    cable = "PE"
    density_g_cm3 = 0.92

Columns: ``path`` and ``cable`` (alias ``label``) are required; ``density_g_cm3``,
``length_m``, ``cross_section_m2`` and ``notes`` are optional.  Paths are relative to
the manifest's folder.  Rows of one cable must agree on density, length and
cross-section (they describe the cable, not the flight).  A row naming a
missing file is an error naming the row.

``--group LABEL=GLOB``
----------------------
Each option adds the files matching ``GLOB`` (relative to the working
directory; ``**`` recurses) to group ``LABEL``; the same label twice adds to
that group.  A group's cable density is taken, in this order, from

1. ``--density LABEL=G_PER_CM3``;
2. the label itself when it is a number (``--group 0.92=...``);
3. the logs' simulator truth sidecars ``<log>.truth.json`` (any key
   ``density_g_cm3`` or ``cable_density_g_cm3`` in it), which must agree;
4. otherwise unknown: the analysis uses its own default and no model
   prediction is made for that group.
"""

from __future__ import annotations

import csv
import glob as _glob
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

from ..errors import LogcheckError
from ..truth import sidecar_path, truth_density

__all__ = ["Group", "LogEntry", "groups_from_specs", "read_manifest", "sidecar_path", "truth_density"]

_COLUMNS = ("path", "cable", "density_g_cm3", "length_m", "cross_section_m2", "notes")
_ALIASES = {"label": "cable"}
_NUMERIC = ("density_g_cm3", "length_m", "cross_section_m2")
_MAX_ROWS = 100_000
_MAX_LABEL = 80
_MAX_NOTES = 2000


@dataclass
class LogEntry:
    """One log in a group.

    ``origin`` names where it came from (``"manifest.csv row 3"`` or
    ``"--group PE=flights/*.bin"``) for error messages.
    """

    path: Path
    origin: str
    notes: str | None = None


@dataclass
class Group:
    """A cable and the logs flown with it.

    Attributes
    ----------
    label : str
        The cable label as given (data: escaped in reports).
    density_g_cm3 : float or None
        Cable density, g/cm^3; None when unknown.
    density_source : str
        ``"manifest"``, ``"--density"``, ``"label"``, ``"truth"`` or ``"unknown"``.
    length_m, cross_section_m2 : float or None
        Optional cable properties (recorded; the model uses the preset's
        values unless the model module accepts overrides).
    entries : list of LogEntry
    """

    label: str
    density_g_cm3: float | None = None
    density_source: str = "unknown"
    length_m: float | None = None
    cross_section_m2: float | None = None
    entries: list[LogEntry] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "density_g_cm3": self.density_g_cm3,
            "density_source": self.density_source,
            "length_m": self.length_m,
            "cross_section_m2": self.cross_section_m2,
            "logs": [str(e.path) for e in self.entries],
            "notes": [e.notes for e in self.entries if e.notes],
        }


def _check_label(label: str, where: str) -> str:
    label = str(label).strip()
    if not label:
        raise LogcheckError(f"{where}: empty cable label")
    if len(label) > _MAX_LABEL:
        raise LogcheckError(f"{where}: cable label longer than {_MAX_LABEL} characters")
    if any(ord(c) < 32 for c in label):
        raise LogcheckError(f"{where}: cable label contains control characters")
    return label


def _positive_number(value: Any, key: str, where: str) -> float | None:
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    if isinstance(value, bool):
        raise LogcheckError(f"{where}: {key} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise LogcheckError(f"{where}: {key} must be a number, got {str(value)[:40]!r}") from None
    if not math.isfinite(x) or x <= 0:
        raise LogcheckError(f"{where}: {key} must be a positive finite number, got {str(value)[:40]!r}")
    return x


def _read_rows(path: Path) -> tuple[list[tuple[str, dict[str, Any]]], str | None]:
    """Rows of a manifest as ``(row name, {column: value})`` plus the baseline it names (TOML only)."""
    suffix = path.suffix.lower()
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise LogcheckError(f"{path}: manifest not found") from None
    except OSError as exc:
        raise LogcheckError(f"{path}: cannot read manifest ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise LogcheckError(f"{path}: manifest is not UTF-8 text") from None
    if suffix == ".toml":
        from logcheck._toml import toml_module

        tomllib = toml_module()
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise LogcheckError(f"{path}: invalid TOML ({exc})") from None
        unknown = sorted(set(doc) - {"log", "baseline"})
        if unknown:
            raise LogcheckError(f"{path}: unknown top-level key(s) {', '.join(unknown)} (expected [[log]] tables, baseline)")
        logs = doc.get("log", [])
        if not isinstance(logs, list) or not all(isinstance(r, dict) for r in logs):
            raise LogcheckError(f"{path}: 'log' must be an array of tables ([[log]])")
        baseline = doc.get("baseline")
        if baseline is not None and not isinstance(baseline, str):
            raise LogcheckError(f"{path}: baseline must be a string")
        return [(f"{path.name} [[log]] #{i}", r) for i, r in enumerate(logs, 1)], baseline
    if suffix in (".csv", ".txt", ""):
        lines = [ln for ln in text.splitlines() if not ln.lstrip().startswith("#")]
        reader = csv.reader(lines)
        try:
            header = next(reader)
        except StopIteration:
            raise LogcheckError(f"{path}: manifest is empty (expected a header row: {','.join(_COLUMNS)})") from None
        header = [h.strip().lower() for h in header]
        rows = []
        for lineno, cells in enumerate(reader, 2):
            if not any(c.strip() for c in cells):
                continue
            if len(cells) > len(header):
                raise LogcheckError(f"{path}: row {lineno}: {len(cells)} cells but the header has {len(header)}")
            rows.append((f"{path.name} row {lineno}", dict(zip(header, (c.strip() for c in cells)))))
            if len(rows) > _MAX_ROWS:
                raise LogcheckError(f"{path}: more than {_MAX_ROWS} rows")
        return rows, None
    raise LogcheckError(f"{path}: unknown manifest type {suffix!r} (use .csv or .toml)")


def read_manifest(path: str | os.PathLike) -> tuple[list[Group], str | None]:
    """Read a CSV or TOML manifest into groups (in first-appearance order) and the baseline it names.

    Raises
    ------
    LogcheckError
        Unknown columns, a missing required value, a non-numeric or
        non-positive number, a row naming a file that does not exist (the
        message names the row), rows of one cable that disagree on its
        properties, or one file listed under two cables.
    """
    path = Path(path)
    rows, baseline = _read_rows(path)
    base = path.parent
    groups: dict[str, Group] = {}
    first_row: dict[tuple[str, str], str] = {}
    seen: dict[Path, tuple[str, str]] = {}
    for where, row in rows:
        row = {_ALIASES.get(str(k).strip().lower(), str(k).strip().lower()): v for k, v in row.items()}
        unknown = sorted(set(row) - set(_COLUMNS))
        if unknown:
            raise LogcheckError(f"{where}: unknown column(s) {', '.join(unknown)} (known: {', '.join(_COLUMNS)})")
        p = row.get("path")
        if p is None or (isinstance(p, str) and not p.strip()):
            raise LogcheckError(f"{where}: missing path")
        if not isinstance(p, str):
            raise LogcheckError(f"{where}: path must be a string (a file name), got {type(p).__name__} {p!r}")
        cab = row.get("cable")
        if isinstance(cab, bool) or (cab is not None and not isinstance(cab, (str, int, float))):
            raise LogcheckError(f"{where}: cable must be a string or a number, got {type(cab).__name__} {cab!r}")
        label = _check_label(cab if cab is not None else "", where)
        values = {k: _positive_number(row.get(k), k, where) for k in _NUMERIC}
        notes = row.get("notes")
        notes = str(notes)[:_MAX_NOTES] if notes not in (None, "") else None
        log_path = Path(str(p).strip()).expanduser()
        if not log_path.is_absolute():
            log_path = base / log_path
        if not log_path.is_file():
            raise LogcheckError(f"{where}: {p}: file not found" if not log_path.exists() else f"{where}: {p}: not a file")
        key = log_path.resolve()
        if key in seen:
            other_where, other_label = seen[key]
            if other_label != label:
                raise LogcheckError(f"{where}: {p}: already listed under cable {other_label!r} ({other_where})")
            raise LogcheckError(f"{where}: {p}: listed twice (also {other_where})")
        seen[key] = (where, label)
        g = groups.get(label)
        if g is None:
            g = groups[label] = Group(label=label)
        for k in _NUMERIC:
            attr = k
            v = values[k]
            if v is None:
                continue
            cur = getattr(g, attr)
            if cur is None:
                setattr(g, attr, v)
                first_row[(label, k)] = where
            elif not math.isclose(cur, v, rel_tol=1e-9):
                raise LogcheckError(f"{where}: {k} {v:g} disagrees with {cur:g} for cable {label!r} ({first_row[(label, k)]})")
        g.entries.append(LogEntry(path=log_path, origin=where, notes=notes))
    if not groups:
        raise LogcheckError(f"{path}: manifest lists no logs")
    for g in groups.values():
        if g.density_g_cm3 is not None:
            g.density_source = "manifest"
        else:
            _fill_density(g, f"{path.name}: cable {g.label!r}")
    return list(groups.values()), baseline


def _parse_assign(spec: str, option: str) -> tuple[str, str]:
    if "=" not in spec:
        raise LogcheckError(f"{option} {spec}: expected LABEL=VALUE")
    label, value = spec.split("=", 1)
    return _check_label(label, f"{option} {spec}"), value.strip()


def _fill_density(g: Group, where: str) -> None:
    """Density from a numeric label, else from the logs' truth sidecars (which must agree)."""
    try:
        d = float(g.label)
    except ValueError:
        d = None
    if d is not None and math.isfinite(d) and d > 0:
        g.density_g_cm3, g.density_source = d, "label"
        return
    found = {e.path.name: truth_density(e.path) for e in g.entries}
    vals = {v for v in found.values() if v is not None}
    if len(vals) > 1:
        detail = ", ".join(f"{k}: {v:g}" for k, v in found.items() if v is not None)
        raise LogcheckError(f"{where}: truth sidecars disagree on cable density ({detail}); "
                            f"give the density explicitly")
    if vals:
        g.density_g_cm3, g.density_source = vals.pop(), "truth"


def groups_from_specs(
    group_specs: Iterable[str],
    density_specs: Iterable[str] = (),
    cwd: str | os.PathLike | None = None,
) -> list[Group]:
    """Build groups from ``--group LABEL=GLOB`` and ``--density LABEL=G_PER_CM3`` options.

    See the module docstring for where each group's density comes from.

    Raises
    ------
    LogcheckError
        A spec without ``=``, a glob matching no file, a file in two groups,
        a ``--density`` for an unknown label or a non-positive density,
        truth sidecars in one group that disagree.
    """
    base = Path(cwd) if cwd is not None else None  # None: relative globs stay relative to the working directory
    groups: dict[str, Group] = {}
    owner: dict[Path, str] = {}
    for spec in group_specs:
        label, pattern = _parse_assign(spec, "--group")
        if not pattern:
            raise LogcheckError(f"--group {spec}: empty glob")
        pat = os.path.expanduser(pattern)
        full = pat if os.path.isabs(pat) or base is None else str(base / pat)
        matches = sorted(Path(m) for m in _glob.glob(full, recursive=True) if os.path.isfile(m))
        matches = [m for m in matches if not m.name.endswith(".truth.json")]
        if not matches:
            raise LogcheckError(f"--group {spec}: no files match {pattern}")
        g = groups.setdefault(label, Group(label=label))
        for m in matches:
            key = m.resolve()
            if key in owner:
                if owner[key] != label:
                    raise LogcheckError(f"--group {spec}: {m} is already in group {owner[key]!r}")
                continue  # same file matched twice for one group: keep once
            owner[key] = label
            g.entries.append(LogEntry(path=m, origin=f"--group {spec}"))
    if not groups:
        raise LogcheckError("--group: give at least one --group LABEL=GLOB (or a manifest)")
    for spec in density_specs:
        label, value = _parse_assign(spec, "--density")
        if label not in groups:
            raise LogcheckError(f"--density {spec}: no group labelled {label!r}")
        groups[label].density_g_cm3 = _positive_number(value, "density", f"--density {spec}")
        groups[label].density_source = "--density"
    for g in groups.values():
        if g.density_g_cm3 is None:
            _fill_density(g, f"--group {g.label}")
    return list(groups.values())


def assign_density(g: Group, densities: set) -> str | None:
    """Give ``g`` the cable density its analyses agree on, when it has none; a warning when they disagree."""
    if g.density_g_cm3 is None and len(densities) == 1:
        d, src = densities.pop()
        g.density_g_cm3, g.density_source = d, f"analysis ({src})"
    elif g.density_g_cm3 is None and len(densities) > 1:
        return (f"group {g.label}: its logs were analysed with different cable densities "
                f"({', '.join(sorted(f'{d:g}' for d, _ in densities))}); no model prediction")
    return None


def shared_sidecar_warnings(groups: Sequence[Group]) -> list[str]:
    """Warn about logs of a group that share a truth sidecar (the .bin and .tlog of one simulated flight)."""
    warnings = []
    for g in groups:
        seen: dict[str, str] = {}
        for e in g.entries:
            sc = sidecar_path(e.path)
            if sc is None:
                continue
            key = str(sc.resolve())
            if key in seen:
                warnings.append(f"group {g.label}: {seen[key]} and {e.path.name} share the truth sidecar "
                                f"{sc.name} (one simulated flight in two formats?): its flights count twice")
            else:
                seen[key] = e.path.name
    return warnings
