"""Writing a results folder atomically, and plain-JSON conversion.

A folder is built as a hidden temporary sibling and renamed into place only when every
file is written; an existing folder is replaced only if :func:`reproduce` wrote it (its
``results.json`` carries :data:`GENERATOR`).
"""

from __future__ import annotations

import contextlib
import json
import math
import secrets
import shutil
from collections.abc import Iterator
from numbers import Integral
from pathlib import Path

import numpy as np

from mrff.errors import ParameterError

#: ``results.json["generator"]``: marks a folder that ``mrff reproduce`` may replace.
GENERATOR = "mrff reproduce"


def check_target(target: Path) -> None:
    if target.exists() and not target.is_dir():
        raise ParameterError(f"out = {str(target)!r} exists and is not a folder; choose a folder")
    if target.is_dir() and any(target.iterdir()) and not _written_by_reproduce(target):
        raise ParameterError(
            f"out = {str(target)!r} exists and was not written by mrff reproduce (no results.json "
            "of it); choose a new folder or remove this one"
        )


def _written_by_reproduce(folder: Path) -> bool:
    try:
        content = json.loads((folder / "results.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(content, dict) and content.get("generator") == GENERATOR


@contextlib.contextmanager
def staging(target: Path) -> Iterator[Path]:
    """A temporary sibling of ``target``, renamed onto it when the block succeeds and
    removed (with any parents this created) when it fails."""
    created = []
    for folder in reversed([target.parent, *target.parent.parents]):
        if not folder.exists():
            created.append(folder)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        staging = _new_sibling(target, "partial")
    except OSError as error:
        _remove_empty(created)
        raise ParameterError(
            f"cannot write into {str(target.parent)!r}: {error.strerror}; choose another --out"
        ) from error
    try:
        yield staging
        _swap(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        _remove_empty(created)
        raise


def _new_sibling(target: Path, kind: str) -> Path:
    """A new hidden folder next to ``target``; ``mkdir`` (unlike ``mkdtemp``) applies the
    umask, so the final folder gets the usual permissions."""
    for _ in range(100):
        folder = target.parent / f".{target.name}.{kind}-{secrets.token_hex(4)}"
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        return folder
    raise FileExistsError(f"cannot create a temporary folder next to {target}")


def _swap(staging: Path, target: Path) -> None:
    """Rename ``staging`` to ``target``; an existing ``target`` is replaced only then."""
    if not target.exists():
        staging.rename(target)
        return
    old = _new_sibling(target, "old")
    target.rename(old / "previous")
    try:
        staging.rename(target)
    except BaseException:
        (old / "previous").rename(target)
        shutil.rmtree(old, ignore_errors=True)
        raise
    shutil.rmtree(old, ignore_errors=True)


def _remove_empty(folders: list[Path]) -> None:
    for folder in reversed(folders):
        with contextlib.suppress(OSError):
            folder.rmdir()


def jsonable(value):
    """Plain JSON types; non-finite floats become None."""
    if isinstance(value, dict):
        return {str(key): jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(item) for item in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (Integral, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value
