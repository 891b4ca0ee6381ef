"""Faults injected into mrff's atomic writes (:mod:`mrff._atomic`), shared by the tests."""

from __future__ import annotations

import os

import mrff._atomic as atomic


def fail_replace_at(monkeypatch, call: int) -> list:
    """Make the ``call``-th ``os.replace`` of an atomic write raise ENOSPC.

    Returns the list of targets passed to ``os.replace`` so far (it grows as they come);
    the calls before the failing one really rename.
    """
    targets = []
    real_replace = os.replace

    def failing_replace(source, target):
        targets.append(target)
        if len(targets) == call:
            raise OSError(28, "No space left on device", str(target))
        real_replace(source, target)

    monkeypatch.setattr(atomic.os, "replace", failing_replace)
    return targets
