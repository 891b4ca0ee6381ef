"""File formats: plants and references in, feedforward tables out.

Readers
    :func:`read_plant` and :func:`read_design_file` read a plant from TOML (``[plant]``
    table), ``.npz`` or MATLAB ``.mat`` files; a TOML file can also hold the reference and
    the design options. :func:`read_reference_csv` reads a piecewise-polynomial reference
    from a knot table (values and derivatives at the knots), which defines it exactly.
    :func:`read_feedforward` reads back a table written by :func:`write_feedforward`.
Writers
    :func:`write_feedforward` writes a :class:`~mrff.signal.FeedforwardSignal` as CSV,
    ``.npz``, MATLAB ``.mat`` (Simulink *From File* array format) or a C header, and
    :func:`write_feedforward_tables` writes several at once, all or nothing.
    :func:`write_reference_csv` writes a reference as a knot table.

Every write is atomic: the data go to a temporary file in the target's directory, which is
renamed onto the target (``os.replace``) only when it is complete. On failure the
temporary file is removed. Every reader raises :class:`~mrff.errors.FileFormatError` naming
the file, what is wrong and what is expected. ``docs/file-formats.md`` documents the
formats.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import re
import tempfile
import tomllib
import zipfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import control
import numpy as np
import scipy.interpolate
import scipy.io

from mrff.errors import FileFormatError, MRFFError, ParameterError
from mrff.plant import as_plant
from mrff.reference import Reference, point_to_point
from mrff.signal import FeedforwardSignal

__all__ = [
    "PLANT_EXTENSIONS",
    "TABLE_EXTENSIONS",
    "DesignFile",
    "check_reference_outputs",
    "read_design_file",
    "read_feedforward",
    "read_plant",
    "read_reference_csv",
    "write_feedforward",
    "write_feedforward_tables",
    "write_reference_csv",
]

PLANT_EXTENSIONS = (".toml", ".npz", ".mat")
TABLE_EXTENSIONS = (".csv", ".npz", ".mat", ".h")

_MATRIX_KEYS = ("A", "B", "C", "D")
_NAME_KEYS = ("inputs", "outputs", "states", "input_units", "output_units", "state_units")
_PLANT_KEYS = (*_MATRIX_KEYS, *_NAME_KEYS, "name")
_REFERENCE_KEYS = ("stroke", "duration", "order", "t0", "file")
_DESIGN_KEYS = ("T_u", "indices", "duration")
_TOP_KEYS = ("plant", "reference", "design", "title", "description")


def _fail(path, message: str) -> FileFormatError:
    return FileFormatError(f"{Path(path)}: {message}")


def _extension(path, allowed: Sequence[str], what: str) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in allowed:
        raise FileFormatError(
            f"{Path(path)}: unknown extension {suffix or '(none)'!r} for a {what}; "
            f"expected one of {', '.join(allowed)}"
        )
    return suffix


# ---- plants -----------------------------------------------------------------------------
@dataclass(frozen=True)
class DesignFile:
    """What a plant file holds: the plant and, from a TOML file, a reference and options.

    Attributes
    ----------
    path : pathlib.Path
        The file read.
    plant : control.StateSpace
        The labelled continuous-time plant, in the file's realization.
    input_units, output_units, state_units : tuple of str or None
        Units of the signals (e.g. ``"N"``, ``"m"``), when the file gives them.
    reference : Reference or None
        From the TOML ``[reference]`` table (point-to-point moves or a knot CSV file).
    T_u : float or None
        Input (hold) period in s from ``[design]``.
    indices : tuple of int or None
        Controllability indices ``(sigma_1, ..., sigma_m)`` from ``[design]``.
    duration : float or None
        Length in s after the reference start to design and verify, from ``[design]``.
    """

    path: Path
    plant: control.StateSpace
    input_units: tuple[str, ...] | None = None
    output_units: tuple[str, ...] | None = None
    state_units: tuple[str, ...] | None = None
    reference: Reference | None = None
    T_u: float | None = None
    indices: tuple[int, ...] | None = None
    duration: float | None = None


def read_plant(path) -> control.StateSpace:
    """Read a continuous-time plant from a ``.toml``, ``.npz`` or ``.mat`` file.

    Parameters
    ----------
    path : str or os.PathLike
        A TOML file with a ``[plant]`` table, an ``.npz`` archive or a MATLAB (v4-v7)
        ``.mat`` file, holding ``A`` ``(n, n)``, ``B`` ``(n, m)``, ``C`` ``(p, n)`` and
        optionally ``D`` ``(p, m)``, plus optional name lists ``inputs``, ``outputs``,
        ``states`` (see ``docs/file-formats.md``).

    Returns
    -------
    control.StateSpace
        Labelled by :func:`mrff.plant.as_plant`; the realization is the file's.

    Raises
    ------
    FileFormatError
        For an unknown extension, a file that cannot be parsed, a missing matrix, a
        non-numeric entry, shapes that do not fit or names of the wrong count.
    FileNotFoundError
        If the file does not exist.
    """
    return read_design_file(path).plant


def read_design_file(path) -> DesignFile:
    """Read a plant file and, for TOML, its ``[reference]`` and ``[design]`` tables.

    Parameters
    ----------
    path : str or os.PathLike
        ``.toml``, ``.npz`` or ``.mat`` (see :func:`read_plant`). In a TOML file,
        ``[reference]`` holds either point-to-point moves (``stroke`` (p values, SI),
        ``duration`` (s), optional ``order`` (odd, default 7) and ``t0`` (s, default 0);
        see :func:`mrff.point_to_point`) or ``file = "knots.csv"`` (a knot table, relative
        to the TOML file's folder; see :func:`read_reference_csv`). ``[design]`` holds
        optional ``T_u`` (s), ``indices`` (list of int) and ``duration`` (s).

    Returns
    -------
    DesignFile

    Raises
    ------
    FileFormatError
        As :func:`read_plant`, and for unknown keys, bad values in ``[reference]`` or
        ``[design]``, or a reference whose output count or names differ from the plant's.
    """
    path = Path(path)
    suffix = _extension(path, PLANT_EXTENSIONS, "plant file")
    if not path.is_file():
        raise FileNotFoundError(2, "No such file", str(path))
    if suffix == ".toml":
        return _read_toml(path)
    entries = _read_npz(path) if suffix == ".npz" else _read_mat(path)
    plant, units = _plant_from_entries(path, entries, "file")
    return DesignFile(path=path, plant=plant, **units)


def _plant_from_entries(path: Path, entries: dict, where: str):
    """Build the plant from raw entries (matrices as nested lists or arrays, names)."""
    missing = [key for key in ("A", "B", "C") if key not in entries]
    if missing:
        raise _fail(
            path,
            f"missing {', '.join(missing)} in the {where}: a plant needs matrices A (n x n), "
            "B (n x m) and C (p x n), and optionally D (p x m)",
        )
    matrices = [_matrix(path, key, entries[key]) for key in _MATRIX_KEYS if key in entries]
    names = {key: _names(path, key, entries[key]) for key in _NAME_KEYS if key in entries}
    name = entries.get("name")
    if name is not None and not isinstance(name, str):
        name = _names(path, "name", name)
        name = name[0] if len(name) == 1 else None
    try:
        plant = as_plant(
            tuple(matrices),
            inputs=names.get("inputs"),
            outputs=names.get("outputs"),
            states=names.get("states"),
            name=name or path.stem,
        )
    except MRFFError as error:
        raise _fail(path, f"{error}") from error
    counts = {
        "input_units": plant.ninputs,
        "output_units": plant.noutputs,
        "state_units": plant.nstates,
    }
    units = {}
    for key, count in counts.items():
        if key in names:
            if len(names[key]) != count:
                raise _fail(path, f"{key} has {len(names[key])} entries for {count} signals")
            units[key] = names[key]
    for key in ("inputs", "outputs", "states"):
        if key in names and len(set(names[key])) != len(names[key]):
            raise _fail(path, f"{key} has repeated names {list(names[key])}; names must differ")
    return plant, units


def _matrix(path: Path, key: str, value) -> np.ndarray:
    """A real 2-D float matrix from nested lists or an array (1-D: one row or column)."""
    if isinstance(value, np.ndarray) and value.dtype.kind not in "biuf":
        raise _fail(path, f"{key} must be a real numeric matrix, got dtype {value.dtype}")
    if isinstance(value, (str, bool)) or _has_non_numbers(value):
        raise _fail(
            path, f"{key} must be a matrix of numbers (an array of rows), got {_brief(value)}"
        )
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise _fail(
            path, f"{key} must be a rectangular matrix (rows of equal length) of numbers"
        ) from error
    if array.ndim == 0:
        array = array.reshape(1, 1)
    if array.ndim > 2:
        raise _fail(path, f"{key} must be 2-D, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise _fail(path, f"{key} contains NaN or infinity; give finite numbers")
    return array


def _has_non_numbers(value) -> bool:
    if isinstance(value, np.ndarray):
        return False
    if isinstance(value, (list, tuple)):
        return any(_has_non_numbers(item) for item in value)
    return isinstance(value, bool) or not isinstance(value, (int, float))


def _brief(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _names(path: Path, key: str, value) -> tuple[str, ...]:
    """A tuple of names from a list of str, a numpy string array or a MATLAB cell/char."""
    if isinstance(value, str):
        return (value,)
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "U":
            return tuple(str(item).strip() for item in value.reshape(-1))
        if value.dtype == object:  # a MATLAB cell array of char
            items = []
            for item in value.reshape(-1):
                if isinstance(item, np.ndarray) and item.dtype.kind == "U" and item.size <= 1:
                    items.append(str(item.reshape(-1)[0]).strip() if item.size else "")
                elif isinstance(item, str):
                    items.append(item)
                else:
                    raise _fail(path, f"{key} must be a cell array of char vectors")
            return tuple(items)
        raise _fail(path, f"{key} must be a list of strings, got an array of dtype {value.dtype}")
    if isinstance(value, (list, tuple)) and all(isinstance(item, str) for item in value):
        return tuple(value)
    raise _fail(path, f"{key} must be a list of strings, got {_brief(value)}")


def _read_toml(path: Path) -> DesignFile:
    try:
        with path.open("rb") as handle:
            document = tomllib.load(handle)
    except tomllib.TOMLDecodeError as error:
        raise _fail(path, f"not valid TOML: {error}") from error
    except UnicodeDecodeError as error:
        raise _fail(path, "not valid TOML: the file is not UTF-8 text") from error
    _known_keys(path, document, _TOP_KEYS, "the top level")
    plant_table = document.get("plant")
    if not isinstance(plant_table, dict):
        raise _fail(
            path,
            "missing [plant] table: give A, B, C (and optional D, inputs, outputs, states) "
            "under [plant]",
        )
    _known_keys(path, plant_table, _PLANT_KEYS, "[plant]")
    plant, units = _plant_from_entries(path, plant_table, "[plant] table")
    design = document.get("design", {})
    if not isinstance(design, dict):
        raise _fail(path, "design must be a table [design]")
    _known_keys(path, design, _DESIGN_KEYS, "[design]")
    T_u = _positive(path, "[design] T_u", design["T_u"], "s") if "T_u" in design else None
    duration = (
        _positive(path, "[design] duration", design["duration"], "s")
        if "duration" in design
        else None
    )
    indices = None
    if "indices" in design:
        indices = design["indices"]
        if not (
            isinstance(indices, list)
            and indices
            and all(isinstance(i, int) and not isinstance(i, bool) for i in indices)
        ):
            raise _fail(path, f"[design] indices must be a list of integers, got {_brief(indices)}")
        indices = tuple(indices)
    reference = None
    if "reference" in document:
        reference = _reference_from_toml(path, document["reference"], plant)
    return DesignFile(
        path=path,
        plant=plant,
        reference=reference,
        T_u=T_u,
        indices=indices,
        duration=duration,
        **units,
    )


def _known_keys(path: Path, table: dict, allowed: Sequence[str], where: str) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise _fail(
            path,
            f"unknown key(s) {', '.join(unknown)} in {where}; expected only {', '.join(allowed)}",
        )


def _positive(path: Path, key: str, value, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(path, f"{key} must be a number in {unit}, got {_brief(value)}")
    if not math.isfinite(value) or value <= 0:
        raise _fail(path, f"{key} must be a positive finite number in {unit}, got {value}")
    return float(value)


def _reference_from_toml(path: Path, table, plant: control.StateSpace) -> Reference:
    if not isinstance(table, dict):
        raise _fail(path, "reference must be a table [reference]")
    _known_keys(path, table, _REFERENCE_KEYS, "[reference]")
    outputs = tuple(plant.output_labels)
    if "file" in table:
        if set(table) != {"file"}:
            raise _fail(path, "[reference] gives either file = '...csv' or moves, not both")
        if not isinstance(table["file"], str):
            raise _fail(path, "[reference] file must be a string (a CSV path)")
        reference = read_reference_csv(path.parent / table["file"])
        check_reference_outputs(reference, outputs, source=path)
        return reference
    missing = [key for key in ("stroke", "duration") if key not in table]
    if missing:
        raise _fail(
            path,
            f"[reference] is missing {', '.join(missing)}: give stroke = [one value per "
            "output, SI units] and duration (s), or file = 'reference.csv'",
        )
    stroke = table["stroke"]
    if isinstance(stroke, (int, float)) and not isinstance(stroke, bool):
        stroke = [stroke]
    stroke = _matrix(path, "[reference] stroke", stroke).reshape(-1)
    if stroke.size != len(outputs):
        raise _fail(
            path,
            f"[reference] stroke has {stroke.size} values but the plant has {len(outputs)} "
            f"outputs {list(outputs)}; give one per output",
        )
    duration = _positive(path, "[reference] duration", table["duration"], "s")
    order = table.get("order", 7)
    if isinstance(order, bool) or not isinstance(order, int):
        raise _fail(path, f"[reference] order must be an odd integer, got {_brief(order)}")
    t0 = table.get("t0", 0.0)
    if isinstance(t0, bool) or not isinstance(t0, (int, float)) or not math.isfinite(t0):
        raise _fail(path, f"[reference] t0 must be a finite number in s, got {_brief(t0)}")
    try:
        return point_to_point(stroke, duration, order=order, t0=float(t0), names=outputs)
    except MRFFError as error:
        raise _fail(path, f"[reference]: {error}") from error


def check_reference_outputs(reference: Reference, outputs: Sequence[str], *, source) -> None:
    """Raise FileFormatError unless ``reference`` has the plant's outputs, in order."""
    if tuple(reference.names) != tuple(outputs):
        raise _fail(
            source,
            f"the reference's outputs {list(reference.names)} differ from the plant's "
            f"outputs {list(outputs)}; name and order the reference columns like the plant",
        )


def _read_npz(path: Path) -> dict:
    if not zipfile.is_zipfile(path):
        raise _fail(path, "not a readable .npz archive (not a zip file); save it with np.savez")
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {key: archive[key] for key in archive.files}
    except ValueError as error:
        raise _fail(
            path,
            "holds pickled objects; save names as numpy string arrays, e.g. "
            "np.array(['f_x', 'tau_y'])",
        ) from error
    except (OSError, zipfile.BadZipFile, EOFError) as error:
        raise _fail(path, f"not a readable .npz archive ({error})") from error


def _read_mat(path: Path) -> dict:
    try:
        contents = scipy.io.loadmat(path, squeeze_me=False, chars_as_strings=True)
    except NotImplementedError as error:  # v7.3 (HDF5) files
        raise _fail(path, "is a MATLAB v7.3 (HDF5) file; save it with save(..., '-v7')") from error
    except Exception as error:  # scipy raises many types (IndexError, ...) on garbage
        raise _fail(path, f"not a readable MATLAB .mat file ({error!r})") from error
    entries = {key: value for key, value in contents.items() if not key.startswith("__")}
    for key in ("name",):
        if key in entries and isinstance(entries[key], np.ndarray):
            entries[key] = _names(path, key, entries[key])
    for key in _MATRIX_KEYS:
        if key in entries and entries[key].dtype == object:
            raise _fail(
                path,
                f"{key} is not a numeric matrix (MATLAB objects such as ss cannot be read); "
                "save the matrices: [A,B,C,D] = ssdata(sys); save(file,'A','B','C','D')",
            )
    return entries


# ---- references as knot tables --------------------------------------------------------
_COLUMN = re.compile(r"^\s*([^\[\]:]+?)\s*(?::\s*d(\d+))?\s*(?:\[([^\]]*)\])?\s*$")


def read_reference_csv(path) -> Reference:
    """Read a piecewise-polynomial reference from a knot table (CSV).

    Parameters
    ----------
    path : str or os.PathLike
        A CSV file. Lines starting with ``#`` are comments. The first other line is the
        header: ``t`` and then, for each output, its name followed by its derivative
        columns ``name:d1``, ``name:d2``, ... (consecutive, in order; a unit in brackets
        may follow any column name, e.g. ``x_m [m]``). Each following row is a knot:
        the instant (s, strictly increasing) and the value and derivatives of each output
        there.

    Returns
    -------
    Reference
        Between consecutive knots, each output is the unique polynomial of degree
        ``2 r + 1`` (``r`` derivative columns) that matches the value and the ``r``
        derivatives at both knots (``scipy.interpolate.BPoly.from_derivatives``): the
        reference is ``C^r`` and defined exactly by the table, not interpolated from
        samples. Before the first knot it holds the first value, after the last the last.

    Raises
    ------
    FileFormatError
        For a bad header, a row of the wrong length, a non-numeric or non-finite entry,
        fewer than two knots or knot times that do not increase.
    """
    path = Path(path)
    _extension(path, (".csv",), "reference knot table")
    header, rows, _ = _read_csv_rows(path)
    if not header or header[0].strip().split("[")[0].strip() != "t":
        raise _fail(path, f"the header must start with 't', got {header[:1]}")
    outputs: list[tuple[str, list[int]]] = []
    for position, cell in enumerate(header[1:], start=1):
        match = _COLUMN.match(cell)
        if not match:
            raise _fail(path, f"column {position + 1} header {cell!r} is not 'name' or 'name:dK'")
        name, order = match.group(1), int(match.group(2) or 0)
        if order == 0:
            if any(name == known for known, _ in outputs):
                raise _fail(path, f"output {name!r} appears twice in the header")
            outputs.append((name, [position]))
            continue
        if not outputs or outputs[-1][0] != name or len(outputs[-1][1]) != order:
            expected = f"{outputs[-1][0]}:d{len(outputs[-1][1])}" if outputs else "an output name"
            raise _fail(
                path,
                f"column {position + 1} header {cell!r} is out of order: expected {expected!r} "
                "or a new output name; each output's columns are name, name:d1, name:d2, ...",
            )
        outputs[-1][1].append(position)
    if not outputs:
        raise _fail(path, "the header names no output: expected t, name, name:d1, ...")
    table = _numeric_rows(path, rows, len(header))
    if table.shape[0] < 2:
        raise _fail(path, f"needs at least two knot rows, got {table.shape[0]}")
    times = table[:, 0]
    if np.any(np.diff(times) <= 0.0):
        row = int(np.argmax(np.diff(times) <= 0.0)) + 2
        raise _fail(path, f"knot times must increase strictly; knot {row} does not")
    references = []
    for name, columns in outputs:
        derivatives = table[:, columns]  # (knots, r + 1)
        bernstein = scipy.interpolate.BPoly.from_derivatives(times, derivatives)
        references.append(Reference.from_ppoly(bernstein, names=[name]))
    names = [name for name, _ in outputs]
    return Reference.stack(references, names=names)


def write_reference_csv(path, reference: Reference, *, derivatives: int | None = None) -> Path:
    """Write a reference as a knot table that :func:`read_reference_csv` reads back.

    Parameters
    ----------
    path : str or os.PathLike
        Target ``.csv`` file; written atomically.
    reference : Reference
        The reference; its break points become the knots.
    derivatives : int, optional
        Derivative columns ``r`` for every output; by default, for each output, the least
        ``r`` with ``2 r + 1`` at least the degree of that output's pieces.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ParameterError
        If ``2 r + 1`` is below an output's degree, or a derivative up to ``r`` jumps at a
        break point: the table could not reproduce the reference exactly.
    """
    path = Path(path)
    _extension(path, (".csv",), "reference knot table")
    coefficients = np.asarray(reference.coefficients)  # (degree + 1, pieces, p)
    used = np.any(coefficients != 0.0, axis=1)  # (degree + 1, p): powers in use, highest first
    degrees = np.where(used.any(axis=0), reference.degree - np.argmax(used, axis=0), 0)
    needed = np.maximum(0, np.ceil((degrees - 1) / 2).astype(int))  # per output
    if derivatives is None:
        orders = needed
    else:
        orders = np.full(reference.n_outputs, int(derivatives))
        if np.any(orders < needed):
            j = int(np.argmax(orders < needed))
            raise ParameterError(
                f"derivatives={int(derivatives)} columns cannot represent the degree "
                f"{degrees[j]} pieces of output {reference.names[j]!r} exactly; use at least "
                f"{needed[j]}"
            )
    interior = np.asarray(reference.continuity)[1:-1]  # (knots - 2, p)
    for j, r in enumerate(orders):
        if interior.size and np.any(interior[:, j] < r):
            raise ParameterError(
                f"output {reference.names[j]!r} is only C^{int(interior[:, j].min())} at a "
                f"break point; a knot table with {r} derivatives needs C^{r} there"
            )
    knots = reference.breakpoints
    count = int(orders.max()) + 1
    columns = [reference.derivatives_at(t, count, side="right") for t in knots[:-1]]
    columns.append(reference.derivatives_at(float(knots[-1]), count, side="left"))
    values = np.stack(columns)  # (knots, count, p)
    header = ["t"]
    blocks = [knots[:, None]]
    for j, name in enumerate(reference.names):
        header += [name] + [f"{name}:d{k}" for k in range(1, orders[j] + 1)]
        blocks.append(values[:, : orders[j] + 1, j])
    body = np.concatenate(blocks, axis=1)
    text = io.StringIO()
    text.write("# mrff reference knot table: value and derivatives of each output at knots\n")
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(header)
    writer.writerows([[repr(float(x)) for x in row] for row in body])
    with _atomic(path) as handle:
        handle.write(text.getvalue().encode())
    return path


def _read_csv_rows(path: Path):
    """Header cells, data rows and ``# key = value`` comments of a CSV file."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise _fail(path, "is not UTF-8 text") from error
    comments = {}
    lines = []
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("#"):
            key, sep, value = stripped[1:].partition("=")
            if sep:
                comments[key.strip()] = value.strip()
        elif stripped:
            lines.append(line)
    if not lines:
        raise _fail(path, "is empty: expected a header line and data rows")
    parsed = list(csv.reader(lines))
    return [cell.strip() for cell in parsed[0]], parsed[1:], comments


def _numeric_rows(path: Path, rows, width: int) -> np.ndarray:
    table = np.empty((len(rows), width))
    for index, row in enumerate(rows):
        if len(row) != width:
            raise _fail(path, f"data row {index + 1} has {len(row)} fields, expected {width}")
        try:
            table[index] = [float(cell) for cell in row]
        except ValueError as error:
            raise _fail(path, f"data row {index + 1} has a non-numeric field: {row}") from error
    if not np.all(np.isfinite(table)):
        raise _fail(path, "contains NaN or infinity; give finite numbers")
    return table


# ---- feedforward tables -------------------------------------------------------------------
def _units(signal: FeedforwardSignal, input_units) -> tuple[str, ...] | None:
    if input_units is None:
        return None
    units = tuple(str(unit) for unit in input_units)
    if len(units) != signal.n_inputs:
        raise ParameterError(
            f"input_units has {len(units)} entries for a signal with {signal.n_inputs} inputs"
        )
    return units


def _identifier(name: str) -> str:
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise ParameterError(
            f"name must be a C/MATLAB identifier (letters, digits, _), got {name!r}"
        )
    return name


def _table_csv(signal: FeedforwardSignal, units, name: str) -> bytes:
    labels = [
        f"{label} [{units[l]}]" if units else label for l, label in enumerate(signal.input_names)
    ]
    text = io.StringIO()
    text.write(f"# mrff feedforward table {name}: row k holds on [t_k, t_k + T_u)\n")
    text.write(f"# T_u = {signal.T_u!r}\n")
    text.write(f"# samples_per_frame = {signal.samples_per_frame}\n")
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(["t [s]", *labels])
    rows = np.concatenate([signal.times[:, None], signal.values], axis=1)
    writer.writerows([[repr(float(x)) for x in row] for row in rows])
    return text.getvalue().encode()


def _table_npz(signal: FeedforwardSignal, units, name: str) -> bytes:
    buffer = io.BytesIO()
    arrays = {
        "times": np.asarray(signal.times),
        "values": np.asarray(signal.values),
        "T_u": np.float64(signal.T_u),
        "samples_per_frame": np.int64(signal.samples_per_frame),
        "input_names": np.array(signal.input_names, dtype=str),
    }
    if units:
        arrays["input_units"] = np.array(units, dtype=str)
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def _table_mat(signal: FeedforwardSignal, units, name: str) -> bytes:
    # Simulink From File array format: row 0 is time, one column per instant. A final
    # column (t_K, 0) ends the last hold interval, so that with "Zero-order hold"
    # interpolation values[K-1] is held on [t_{K-1}, t_K) and the input is zero after.
    K, m = signal.values.shape
    table = np.zeros((1 + m, K + 1))
    table[0, :K] = signal.times
    table[0, K] = signal.times[0] + K * signal.T_u
    table[1:, :K] = signal.values.T
    buffer = io.BytesIO()
    # one variable only: From File then has no choice to make
    scipy.io.savemat(buffer, {name: table}, format="5", do_compression=False, oned_as="row")
    return buffer.getvalue()


def _c_double(value: float) -> str:
    text = format(float(value), ".17g")
    if not any(mark in text for mark in ".eEn"):
        text += ".0"
    return text


def _table_h(signal: FeedforwardSignal, units, name: str) -> bytes:
    K, m = signal.values.shape
    macro = name.upper()
    guard = f"MRFF_{macro}_H"
    lines = [
        f"/* mrff feedforward table {name}: {K} samples of {m} inputs at T_u = {signal.T_u!r} s.",
        f" * {name}_values[k][l] is input l held on [{name}_times[k], {name}_times[k] + T_u).",
        " * Inputs: "
        + ", ".join(
            f"{label} [{units[l]}]" if units else label
            for l, label in enumerate(signal.input_names)
        )
        + ". Values have 17 significant digits: they read back exactly. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        f"#define {macro}_K {K}",
        f"#define {macro}_M {m}",
        f"#define {macro}_T_U {_c_double(signal.T_u)}",
        f"#define {macro}_SAMPLES_PER_FRAME {signal.samples_per_frame}",
        "",
        f"static const double {name}_times[{macro}_K] = {{",
    ]
    lines += [f"    {_c_double(t)}," for t in signal.times]
    lines += ["};", "", f"static const double {name}_values[{macro}_K][{macro}_M] = {{"]
    lines += ["    {" + ", ".join(_c_double(v) for v in row) + "}," for row in signal.values]
    lines += ["};", "", f"#endif /* {guard} */", ""]
    return "\n".join(lines).encode()


_TABLE_WRITERS = {".csv": _table_csv, ".npz": _table_npz, ".mat": _table_mat, ".h": _table_h}


def _table_bytes(path: Path, signal: FeedforwardSignal, input_units, name: str) -> bytes:
    if not isinstance(signal, FeedforwardSignal):
        raise ParameterError(f"signal must be a FeedforwardSignal, got {type(signal).__name__}")
    suffix = _extension(path, TABLE_EXTENSIONS, "feedforward table")
    return _TABLE_WRITERS[suffix](signal, _units(signal, input_units), _identifier(name))


def write_feedforward(
    path, signal: FeedforwardSignal, *, input_units=None, name: str = "u_ff"
) -> Path:
    """Write a feedforward table, in the format named by the extension, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Target file: ``.csv``, ``.npz``, ``.mat`` (Simulink From File) or ``.h`` (C).
    signal : FeedforwardSignal
        ``K`` held values of ``m`` inputs at period ``T_u``.
    input_units : sequence of str, optional
        Unit of each input (``"N"``, ``"N m"``), written into the headers.
    name : str
        Variable name in the ``.mat`` file and prefix of the C identifiers.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FileFormatError
        For an unknown extension.
    ParameterError
        For a bad ``name`` or a wrong number of units.
    """
    return write_feedforward_tables([path], signal, input_units=input_units, name=name)[0]


def write_feedforward_tables(
    paths: Sequence, signal: FeedforwardSignal, *, input_units=None, name: str = "u_ff"
) -> tuple[Path, ...]:
    """Write the same table to several files, all or nothing.

    Every file is first written in full to a temporary file beside its target; only
    when all are complete are they renamed onto the targets. If anything fails, the
    temporary files and the targets already renamed in this call are removed, so no
    partial set of outputs remains (files of the same name that existed before are
    replaced only on success).

    Parameters
    ----------
    paths : sequence of str or os.PathLike
        Targets; the extension of each picks its format (see :func:`write_feedforward`).
    signal, input_units, name
        As :func:`write_feedforward`.

    Returns
    -------
    tuple of pathlib.Path
    """
    paths = [Path(path) for path in paths]
    contents = [_table_bytes(path, signal, input_units, name) for path in paths]
    return _write_all(paths, contents)


def _write_all(paths: Sequence[Path], contents: Sequence[bytes]) -> tuple[Path, ...]:
    temporaries: list[str] = []
    placed: list[Path] = []
    try:
        for path, data in zip(paths, contents, strict=True):
            temporaries.append(_write_temporary(path, data))
        for temporary, path in zip(temporaries, paths, strict=True):
            os.replace(temporary, path)
            placed.append(path)
    except BaseException:
        for temporary in temporaries:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(temporary)
        for path in placed:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
        raise
    return tuple(paths)


def _write_temporary(path: Path, data: bytes) -> str:
    descriptor, temporary = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"
    )
    try:
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        # mkstemp makes the file private (0600); give it the mode a plain open() would
        os.chmod(temporary, _file_mode(path))
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise
    return temporary


def _file_mode(path: Path) -> int:
    try:
        return path.stat().st_mode & 0o777  # keep the mode of the file being replaced
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


@contextlib.contextmanager
def _atomic(path: Path) -> Iterator[io.BytesIO]:
    buffer = io.BytesIO()
    yield buffer
    _write_all([path], [buffer.getvalue()])


def read_feedforward(path, *, T_u: float | None = None) -> FeedforwardSignal:
    """Read a feedforward table written by :func:`write_feedforward` (``.csv``, ``.npz``,
    ``.mat``).

    Parameters
    ----------
    path : str or os.PathLike
        The table file.
    T_u : float, optional
        Hold period in s, for a ``.mat`` table (which holds only the From File matrix)
        or a CSV without a ``# T_u = ...`` line; by default ``(t_last - t_0) / (K - 1)``
        from the time column.

    Returns
    -------
    FeedforwardSignal
        ``.csv`` and ``.npz`` tables read back exactly, with names and
        ``samples_per_frame``; a ``.mat`` table has ``samples_per_frame = 1`` and default
        input names.

    Raises
    ------
    FileFormatError
        For an unknown extension or a malformed table.
    """
    path = Path(path)
    suffix = _extension(path, (".csv", ".npz", ".mat"), "feedforward table to read")
    if not path.is_file():
        raise FileNotFoundError(2, "No such file", str(path))
    samples_per_frame = 1
    names = None
    if suffix == ".csv":
        header, rows, comments = _read_csv_rows(path)
        table = _numeric_rows(path, rows, len(header))
        if table.shape[1] < 2 or table.shape[0] < 1:
            raise _fail(path, "needs a time column, at least one input column and one row")
        times, values = table[:, 0], table[:, 1:]
        names = [cell.split("[")[0].strip() for cell in header[1:]]
        try:
            if "T_u" in comments and T_u is None:
                T_u = float(comments["T_u"])
            samples_per_frame = int(comments.get("samples_per_frame", 1))
        except ValueError as error:
            raise _fail(path, f"bad '# key = value' comment ({error})") from error
    elif suffix == ".npz":
        entries = _read_npz(path)
        missing = [key for key in ("times", "values") if key not in entries]
        if missing:
            raise _fail(path, f"missing {', '.join(missing)}: expected times (K,), values (K, m)")
        times, values = entries["times"], entries["values"]
        if T_u is None and "T_u" in entries:
            T_u = float(entries["T_u"])
        if "samples_per_frame" in entries:
            samples_per_frame = int(entries["samples_per_frame"])
        if "input_names" in entries:
            names = _names(path, "input_names", entries["input_names"])
    else:
        entries = _read_mat(path)
        matrices = [value for value in entries.values() if isinstance(value, np.ndarray)]
        if len(matrices) != 1 or matrices[0].ndim != 2 or matrices[0].shape[0] < 2:
            raise _fail(path, "expected one (1 + m) x K matrix whose first row is time (From File)")
        table = np.asarray(matrices[0], dtype=float)
        if table.shape[1] >= 2 and np.all(table[1:, -1] == 0.0):
            table = table[:, :-1]  # the end-of-table column (t_K, 0)
        times, values = table[0], table[1:].T
    times = np.asarray(times, dtype=float).reshape(-1)
    if T_u is None:
        if times.size < 2:
            raise _fail(path, "one row only: give T_u, the hold period")
        T_u = (times[-1] - times[0]) / (times.size - 1)
    try:
        return FeedforwardSignal(
            times=times,
            values=values,
            T_u=T_u,
            samples_per_frame=samples_per_frame,
            input_names=names,
        )
    except MRFFError as error:
        raise _fail(path, f"{error}") from error
