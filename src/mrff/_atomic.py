"""Atomic file writes: all targets appear complete, or none does.

Each file is first written in full to a temporary file in its target's directory (same
file system, so the rename is atomic), flushed and ``fsync``-ed; only when every one is
complete are they renamed onto the targets with :func:`os.replace`. A target that already
exists is first moved aside to a hidden backup name in its folder (``os.replace`` again).
On any failure the temporary files and the targets already placed in the same call are
removed and the backups are moved back, so the previous versions of the files survive; on
success the backups are deleted.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

__all__ = ["atomic_file", "missing_folders", "write_all"]


def write_all(paths: Sequence[Path], contents: Sequence[bytes]) -> tuple[Path, ...]:
    """Write ``contents[i]`` to ``paths[i]`` for every ``i``, all or nothing.

    Parameters
    ----------
    paths : sequence of pathlib.Path
        Targets, in distinct locations; their folders must exist.
    contents : sequence of bytes
        The full contents of each target.

    Returns
    -------
    tuple of pathlib.Path
        ``paths``.

    Raises
    ------
    OSError
        When a file cannot be written or renamed. Then no target is left changed: new
        files are removed and files that existed before hold their old contents again.
    """
    temporaries: list[str] = []
    placed: list[Path] = []
    backups: list[tuple[str, Path]] = []  # (backup name, target) of the targets moved aside
    try:
        for path, data in zip(paths, contents, strict=True):
            temporaries.append(_write_temporary(path, data))
        for temporary, path in zip(temporaries, paths, strict=True):
            if os.path.lexists(path):
                backup = _backup_name(path)
                try:
                    os.replace(path, backup)
                except BaseException:
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(backup)  # the empty placeholder
                    raise
                backups.append((backup, path))
            os.replace(temporary, path)
            placed.append(path)
    except BaseException:
        for temporary in temporaries:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(temporary)
        for path in placed:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
        for backup, path in reversed(backups):
            # best effort: a backup that cannot be moved back stays under its hidden name
            with contextlib.suppress(OSError):
                os.replace(backup, path)
        raise
    for backup, _ in backups:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(backup)
    return tuple(paths)


def _backup_name(path: Path) -> str:
    # a fresh hidden name beside the target (same folder, so the rename is atomic)
    descriptor, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".old")
    os.close(descriptor)
    return name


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
def atomic_file(path: Path) -> Iterator[io.BytesIO]:
    buffer = io.BytesIO()
    yield buffer
    write_all([path], [buffer.getvalue()])


@contextlib.contextmanager
def missing_folders(folder: Path) -> Iterator[list[Path]]:
    """Create ``folder`` and its missing parents; if the block fails, remove them again.

    Only the folders created here are removed, innermost first, and only while they are
    empty. Yields the list of folders created.
    """
    created: list[Path] = []
    try:
        for parent in [folder, *folder.parents][::-1]:
            if not parent.exists():
                parent.mkdir()
                created.append(parent)
        yield created
    except BaseException:
        for parent in reversed(created):
            try:
                parent.rmdir()
            except OSError:
                break
        raise
