"""Faults injected into mrff's write protocol (:mod:`mrff.files.atomic`), shared by the tests."""

from __future__ import annotations

import errno
import os
import signal

import mrff.files.atomic as atomic

#: The ``os`` functions through which the write protocol changes the file system.
PROTOCOL_CALLS = ("open", "write", "fsync", "fchmod", "link", "replace", "rename", "unlink")


def fail_replace_at(monkeypatch, call: int) -> list:
    """Make the ``call``-th rename step of an atomic write raise ENOSPC.

    The rename steps are ``os.link`` (the backup of an existing target) and
    ``os.replace`` (a backup or a new file put in place), counted together. Returns the
    list of targets passed to them so far (it grows as they come); the calls before the
    failing one really happen.
    """
    targets = []
    for name in ("replace", "link"):
        real = getattr(os, name)

        def failing(source, target, *args, _real=real, **kwargs):
            targets.append(target)
            if len(targets) == call:
                raise OSError(errno.ENOSPC, "No space left on device", str(target))
            return _real(source, target, *args, **kwargs)

        monkeypatch.setattr(atomic.os, name, failing)
    return targets


class StepFaults:
    """Count every file system call of the protocol; fault the ``fail_at``-th one.

    ``fault`` is an exception instance to raise, or ``"SIGTERM"``/``"SIGINT"`` to send that
    signal to this process (the real call then still happens, as a signal arrives between
    two steps). ``fail_at = 0`` only counts. ``log`` lists the calls by name.
    """

    def __init__(self, monkeypatch, modules, fail_at: int = 0, fault=None, calls=PROTOCOL_CALLS):
        self.fail_at, self.fault, self.log = fail_at, fault, []
        for module in modules:
            for name in calls:
                monkeypatch.setattr(module.os, name, self._wrap(name, getattr(os, name)))

    def _wrap(self, name, real):
        def call(*args, **kwargs):
            self.log.append(name)
            if len(self.log) == self.fail_at:
                if isinstance(self.fault, str):
                    os.kill(os.getpid(), getattr(signal, self.fault))
                else:
                    raise self.fault
            return real(*args, **kwargs)

        return call


def snapshot(folder) -> dict:
    """Every entry under ``folder`` (hidden ones too) -> its bytes (``None`` for folders)."""
    result = {}
    for root, folders, files in os.walk(folder):
        for name in folders:
            result[os.path.relpath(os.path.join(root, name), folder)] = None
        for name in files:
            path = os.path.join(root, name)
            with open(path, "rb") as handle:
                result[os.path.relpath(path, folder)] = handle.read()
    return result
