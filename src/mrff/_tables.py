"""Feedforward tables out and back in: CSV, ``.npz``, Simulink ``.mat`` and C header.

Public through :mod:`mrff.files` (:func:`write_feedforward`,
:func:`write_feedforward_tables`, :func:`read_feedforward`).
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import scipy.io

from mrff._atomic import write_all
from mrff._file_readers import (
    check_extension,
    fail,
    name_list,
    numeric_rows,
    read_csv_rows,
    read_mat,
    read_npz,
)
from mrff.errors import MRFFError, ParameterError
from mrff.signal import FeedforwardSignal

__all__ = ["TABLE_EXTENSIONS", "read_feedforward", "write_feedforward", "write_feedforward_tables"]

TABLE_EXTENSIONS = (".csv", ".npz", ".mat", ".h")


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
    # column (t_K, values[K-1]) ends the last hold interval: with "Zero-order hold"
    # interpolation values[K-1] is held on [t_{K-1}, t_K], and after t_K "Hold final value"
    # keeps holding it (a held position needs its holding force, e.g. a spring's), while
    # "Setting to zero" gives zero from t_K on.
    K, m = signal.values.shape
    table = np.empty((1 + m, K + 1))
    table[0, :K] = signal.times
    table[0, K] = signal.times[0] + K * signal.T_u
    table[1:, :K] = signal.values.T
    table[1:, K] = signal.values[-1]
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
    suffix = check_extension(path, TABLE_EXTENSIONS, "feedforward table")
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
    when all are complete are they renamed onto the targets (a target that exists is
    first moved aside to a hidden backup beside it). If anything fails, the temporary
    files and the targets already renamed in this call are removed and the backups are
    moved back, so no partial set of outputs remains and files of the same name that
    existed before keep their old contents.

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
    return write_all(paths, contents)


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
        input names, and its last column is dropped when it is the end-of-table column
        that :func:`write_feedforward` adds (the values of the column before it, or zeros).

    Raises
    ------
    FileFormatError
        For an unknown extension or a malformed table.
    """
    path = Path(path)
    suffix = check_extension(path, (".csv", ".npz", ".mat"), "feedforward table to read")
    if not path.is_file():
        raise FileNotFoundError(2, "No such file", str(path))
    samples_per_frame = 1
    names = None
    if suffix == ".csv":
        header, rows, comments = read_csv_rows(path)
        table = numeric_rows(path, rows, len(header))
        if table.shape[1] < 2 or table.shape[0] < 1:
            raise fail(path, "needs a time column, at least one input column and one row")
        times, values = table[:, 0], table[:, 1:]
        names = [cell.split("[")[0].strip() for cell in header[1:]]
        try:
            if "T_u" in comments and T_u is None:
                T_u = float(comments["T_u"])
            samples_per_frame = int(comments.get("samples_per_frame", 1))
        except ValueError as error:
            raise fail(path, f"bad '# key = value' comment ({error})") from error
    elif suffix == ".npz":
        entries = read_npz(path)
        missing = [key for key in ("times", "values") if key not in entries]
        if missing:
            raise fail(path, f"missing {', '.join(missing)}: expected times (K,), values (K, m)")
        times, values = entries["times"], entries["values"]
        if T_u is None and "T_u" in entries:
            T_u = float(entries["T_u"])
        if "samples_per_frame" in entries:
            samples_per_frame = int(entries["samples_per_frame"])
        if "input_names" in entries:
            names = name_list(path, "input_names", entries["input_names"])
    else:
        entries = read_mat(path)
        matrices = [value for value in entries.values() if isinstance(value, np.ndarray)]
        if len(matrices) != 1 or matrices[0].ndim != 2 or matrices[0].shape[0] < 2:
            raise fail(path, "expected one (1 + m) x K matrix whose first row is time (From File)")
        table = np.asarray(matrices[0], dtype=float)
        # the end-of-table column (t_K, values[K-1]), or (t_K, 0) as earlier mrff wrote it
        if table.shape[1] >= 2 and (
            np.array_equal(table[1:, -1], table[1:, -2]) or np.all(table[1:, -1] == 0.0)
        ):
            table = table[:, :-1]
        times, values = table[0], table[1:].T
    times = np.asarray(times, dtype=float).reshape(-1)
    if T_u is None:
        if times.size < 2:
            raise fail(path, "one row only: give T_u, the hold period")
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
        raise fail(path, f"{error}") from error
