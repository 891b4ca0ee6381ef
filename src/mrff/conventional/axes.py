"""One SISO model per axis: the per-axis designs of conventional method 1 and the PID.

Axis ``i`` drives plant input ``i`` and is measured by plant output ``i``.
"""

from __future__ import annotations

from collections.abc import Sequence

import control

from mrff._validate import sequence_argument
from mrff.errors import DimensionError
from mrff.plant import as_plant

__all__ = ["siso_axis_models"]


def siso_axis_models(
    models: Sequence, count: int, *, what: str, against: str
) -> list[control.StateSpace]:
    """``models`` as labelled SISO plants, checked to be ``count`` of them.

    Parameters
    ----------
    models : sequence of plant
        One SISO model per axis (anything :func:`mrff.plant.as_plant` accepts).
    count : int
        The number of axes expected.
    what : str
        What a model is called in messages, e.g. ``"nominal model"``.
    against : str
        What fixes ``count``, for the message, e.g. ``"a reference with 2 outputs"``.

    Returns
    -------
    list of control.StateSpace

    Raises
    ------
    MRFFTypeError
        If ``models`` is not a sequence (a single plant, a string) or holds a non-plant.
    DimensionError
        If there are not ``count`` models or one of them is not SISO.
    """
    items = sequence_argument(models, f"the {what}s", what=f"SISO plants, one per axis ({count})")
    plants = [as_plant(model) for model in items]
    if len(plants) != count:
        raise DimensionError(f"{len(plants)} {what}s for {against}")
    for axis, plant in enumerate(plants):
        if plant.ninputs != 1 or plant.noutputs != 1:
            raise DimensionError(
                f"{what} {axis} must be SISO, got {plant.noutputs}x{plant.ninputs}"
            )
    return plants
