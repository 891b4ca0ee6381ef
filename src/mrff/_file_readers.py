"""Pieces shared by the file formats: error messages, extensions, CSV, ``.npz``, ``.mat``.

Every reader of :mod:`mrff.files` reports a bad file with :func:`fail`, a
:class:`~mrff.errors.FileFormatError` whose message starts with the file's path.
"""

from __future__ import annotations

import csv
import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import scipy.io

from mrff.errors import FileFormatError

__all__ = [
    "MATRIX_KEYS",
    "brief",
    "check_extension",
    "fail",
    "name_list",
    "numeric_rows",
    "read_csv_rows",
    "read_mat",
    "read_npz",
]

MATRIX_KEYS = ("A", "B", "C", "D")


def fail(path, message: str) -> FileFormatError:
    return FileFormatError(f"{Path(path)}: {message}")


def check_extension(path, allowed: Sequence[str], what: str) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in allowed:
        raise FileFormatError(
            f"{Path(path)}: unknown extension {suffix or '(none)'!r} for a {what}; "
            f"expected one of {', '.join(allowed)}"
        )
    return suffix


def brief(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def name_list(path: Path, key: str, value) -> tuple[str, ...]:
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
                    raise fail(path, f"{key} must be a cell array of char vectors")
            return tuple(items)
        raise fail(path, f"{key} must be a list of strings, got an array of dtype {value.dtype}")
    if isinstance(value, (list, tuple)) and all(isinstance(item, str) for item in value):
        return tuple(value)
    raise fail(path, f"{key} must be a list of strings, got {brief(value)}")


def read_npz(path: Path) -> dict:
    if not zipfile.is_zipfile(path):
        raise fail(path, "not a readable .npz archive (not a zip file); save it with np.savez")
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {key: archive[key] for key in archive.files}
    except ValueError as error:
        raise fail(
            path,
            "holds pickled objects; save names as numpy string arrays, e.g. "
            "np.array(['f_x', 'tau_y'])",
        ) from error
    except (OSError, zipfile.BadZipFile, EOFError) as error:
        raise fail(path, f"not a readable .npz archive ({error})") from error


def read_mat(path: Path) -> dict:
    try:
        contents = scipy.io.loadmat(path, squeeze_me=False, chars_as_strings=True)
    except NotImplementedError as error:  # v7.3 (HDF5) files
        raise fail(path, "is a MATLAB v7.3 (HDF5) file; save it with save(..., '-v7')") from error
    except Exception as error:  # scipy raises many types (IndexError, ...) on garbage
        raise fail(path, f"not a readable MATLAB .mat file ({error!r})") from error
    entries = {key: value for key, value in contents.items() if not key.startswith("__")}
    for key in ("name",):
        if key in entries and isinstance(entries[key], np.ndarray):
            entries[key] = name_list(path, key, entries[key])
    for key in MATRIX_KEYS:
        if key in entries and entries[key].dtype == object:
            raise fail(
                path,
                f"{key} is not a numeric matrix (MATLAB objects such as ss cannot be read); "
                "save the matrices: [A,B,C,D] = ssdata(sys); save(file,'A','B','C','D')",
            )
    return entries


def read_csv_rows(path: Path):
    """Header cells, data rows and ``# key = value`` comments of a CSV file."""
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as error:
        raise fail(path, "is not UTF-8 text") from error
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
        raise fail(path, "is empty: expected a header line and data rows")
    parsed = list(csv.reader(lines))
    return [cell.strip() for cell in parsed[0]], parsed[1:], comments


def numeric_rows(path: Path, rows, width: int) -> np.ndarray:
    table = np.empty((len(rows), width))
    for index, row in enumerate(rows):
        if len(row) != width:
            raise fail(path, f"data row {index + 1} has {len(row)} fields, expected {width}")
        try:
            table[index] = [float(cell) for cell in row]
        except ValueError as error:
            raise fail(path, f"data row {index + 1} has a non-numeric field: {row}") from error
    if not np.all(np.isfinite(table)):
        raise fail(path, "contains NaN or infinity; give finite numbers")
    return table
