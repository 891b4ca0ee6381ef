"""Pickle round trips that keep values and read-only flags (objects sent to worker processes)."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np


def arrays_of(value, path: str = "") -> dict[str, np.ndarray]:
    """Every ndarray reachable through dataclass fields, dicts, tuples and lists, by path."""
    found: dict[str, np.ndarray] = {}
    if isinstance(value, np.ndarray):
        found[path] = value
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for item in dataclasses.fields(value):
            found.update(arrays_of(getattr(value, item.name), f"{path}.{item.name}"))
    elif isinstance(value, dict):
        for key, item in value.items():
            found.update(arrays_of(item, f"{path}[{key!r}]"))
    elif isinstance(value, (tuple, list)):
        for index, item in enumerate(value):
            found.update(arrays_of(item, f"{path}[{index}]"))
    return found


def assert_pickle_round_trip(value):
    """Pickle and unpickle ``value``: same type, same arrays (bit for bit), and every array
    that was read-only is still read-only. Returns the copy."""
    copy = pickle.loads(pickle.dumps(value))
    assert type(copy) is type(value)
    before, after = arrays_of(value), arrays_of(copy)
    assert before.keys() == after.keys()
    for path, array in before.items():
        np.testing.assert_array_equal(after[path], array, err_msg=path)
        assert after[path].dtype == array.dtype, path
        if not array.flags.writeable:
            assert not after[path].flags.writeable, f"{path} became writeable"
    return copy
