"""Writing a results folder all or nothing, without touching files it did not write.

A new folder is built as a hidden temporary sibling and renamed into place when every file
is written. Into an existing folder, the files are built in a hidden temporary folder inside
it and then moved onto their names one by one with the protocol of :mod:`mrff.files.atomic`
(backups kept until every rename succeeded; any failure or interrupt restores the previous
files). Files of an earlier run (listed in its ``results.json``, which carries
:data:`GENERATOR`) are replaced, and those the new run does not write are removed with the
same protocol. A folder that holds anything else (a *foreign* file) is refused, naming the
files, unless ``merge=True``: then foreign files are left exactly as they are, and a
foreign file with the name of a new output is still refused.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import shutil
from collections.abc import Iterator
from numbers import Integral
from pathlib import Path

import numpy as np

from mrff.errors import ParameterError
from mrff.files.atomic import Transaction, deferred_signals, remove_empty

#: ``results.json["generator"]``: marks a folder that ``mrff reproduce`` wrote.
GENERATOR = "mrff reproduce"
#: Foreign files named in a refusal; the others are counted.
_NAMED = 8
_STAGING_PREFIX = ".mrff-reproduce-"


def check_target(target: Path, *, merge: bool = False) -> None:
    """Refuse an output folder that ``reproduce`` must not write into.

    Raises
    ------
    ParameterError
        If ``target`` is the file system root, the working directory or one of its
        parents, exists and is not a folder, or holds files an earlier ``reproduce`` did
        not write (unless ``merge``).
    """
    _check_not_a_workplace(target)
    if target.exists() and not target.is_dir():
        raise ParameterError(f"out = {str(target)!r} exists and is not a folder; choose a folder")
    if target.is_dir() and not merge:
        foreign = foreign_entries(target)
        if foreign:
            raise ParameterError(_foreign_message(target, foreign))


def _check_not_a_workplace(target: Path) -> None:
    resolved = Path(os.path.realpath(target))
    if resolved == Path(resolved.anchor):
        raise ParameterError(
            f"out = {str(target)!r} is the root of the file system; mrff reproduce writes a "
            "results folder of its own: choose a new folder such as ./mrff-results"
        )
    cwd = Path(os.path.realpath(Path.cwd()))
    if resolved == cwd or resolved in cwd.parents:
        where = "the current directory" if resolved == cwd else "a parent of the current directory"
        raise ParameterError(
            f"out = {str(target)!r} is {where}; mrff reproduce writes a results folder of its "
            "own, which must not be where you work: choose a new folder such as ./mrff-results"
        )


def _foreign_message(target: Path, foreign: list[str]) -> str:
    shown = ", ".join(repr(name) for name in foreign[:_NAMED])
    more = f" and {len(foreign) - _NAMED} more" if len(foreign) > _NAMED else ""
    return (
        f"out = {str(target)!r} holds {len(foreign)} file(s) not written by mrff reproduce: "
        f"{shown}{more}; choose a new folder, move them away, or pass --merge to write the "
        "results beside them (they are left untouched)"
    )


def own_files(folder: Path) -> set[str]:
    """Names in ``folder`` that an earlier ``reproduce`` wrote (its ``results.json``'s
    ``files``); empty if the folder has no ``results.json`` of ``reproduce``."""
    try:
        content = json.loads((folder / "results.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return set()
    if not isinstance(content, dict) or content.get("generator") != GENERATOR:
        return set()
    listed = content.get("files")
    names = {"results.json"}
    if isinstance(listed, list):
        names |= {name for name in listed if _plain_name(name)}
    return {name for name in names if (folder / name).is_file() or (folder / name).is_symlink()}


def _plain_name(name) -> bool:
    return (
        isinstance(name, str)
        and name not in ("", ".", "..")
        and not name.startswith(".")
        and "/" not in name
        and os.sep not in name
        and (os.altsep is None or os.altsep not in name)
    )


def foreign_entries(folder: Path, *, ignore: tuple[str, ...] = ()) -> list[str]:
    """Sorted names in ``folder`` that an earlier ``reproduce`` did not write."""
    own = own_files(folder)
    return sorted(name for name in os.listdir(folder) if name not in own and name not in ignore)


@contextlib.contextmanager
def staging(target: Path, *, merge: bool = False) -> Iterator[Path]:
    """A hidden temporary folder whose files become ``target``'s when the block succeeds.

    On any failure or interrupt the temporary folder (and any parent folders this
    created) is removed and ``target`` holds exactly what it held before.
    """
    created: list[Path] = []
    folder = None
    try:
        with deferred_signals():
            for parent in reversed([target.parent, *target.parent.parents]):
                if not parent.exists():
                    parent.mkdir()
                    created.append(parent)
            existing = target.is_dir()
            if existing:
                folder = _new_folder(target, _STAGING_PREFIX, ".partial")
            else:
                folder = _new_folder(target.parent, f".{target.name[:120]}.", ".partial")
    except BaseException as error:
        with deferred_signals():
            _remove_folder(folder)
            remove_empty(created)
        if isinstance(error, OSError):
            raise ParameterError(
                f"cannot write into {str(error.filename or target)!r}: {error.strerror}; "
                "choose another --out"
            ) from error
        raise
    try:
        yield folder
        if existing:
            _merge(folder, target, merge=merge)
        else:
            with deferred_signals():
                os.rename(folder, target)
    except BaseException:
        with deferred_signals():
            _remove_folder(folder)
            remove_empty(created)
        raise


def _remove_folder(folder: Path | None) -> None:
    """Remove a temporary folder of this run (and what is in it); tried twice."""
    for _ in range(2):
        if folder is None or not os.path.lexists(folder):
            return
        shutil.rmtree(folder, ignore_errors=True)


def _new_folder(parent: Path, prefix: str, suffix: str) -> Path:
    """A new hidden folder in ``parent``; ``mkdir`` (unlike ``mkdtemp``) applies the
    umask, so the final folder gets the usual permissions."""
    for _ in range(100):
        folder = parent / f"{prefix}{secrets.token_hex(6)}{suffix}"
        try:
            folder.mkdir()
        except FileExistsError:
            continue
        return folder
    raise FileExistsError(f"cannot create a temporary folder in {parent}")


def _merge(staged: Path, target: Path, *, merge: bool) -> None:
    """Move the files of ``staged`` onto ``target``'s; retire the earlier run's others."""
    new = sorted(os.listdir(staged))
    own = own_files(target)
    foreign = foreign_entries(target, ignore=(staged.name,))
    # checked again: files may have been added while the study ran
    if foreign and not merge:
        raise ParameterError(_foreign_message(target, foreign))
    clash = sorted(set(foreign) & set(new))
    if clash:
        raise ParameterError(
            f"out = {str(target)!r} holds files not written by mrff reproduce with the names "
            f"of its outputs: {', '.join(map(repr, clash[:_NAMED]))}; move them away or "
            "choose a new folder"
        )
    with deferred_signals() as pending:
        transaction = Transaction(pending)
        try:
            for name in new:
                transaction.place(staged / name, target / name)
            for name in sorted(own - set(new)):
                transaction.retire(target / name)
        except BaseException as error:
            transaction.rollback()
            for problem in transaction.problems:
                error.add_note(problem)
            raise
        transaction.finish()
        for _ in range(2):  # empty now: every file was moved
            with contextlib.suppress(OSError):
                os.rmdir(staged)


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
