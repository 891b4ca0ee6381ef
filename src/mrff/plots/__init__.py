"""Figures. This package is the only part of mrff that imports matplotlib.

Every function returns a ``matplotlib.figure.Figure`` built without pyplot's global state
(so it works headless and in threads); save it with ``figure.savefig(path)``.
"""

from mrff.plots._beyond import multi_axis_error_figure, preactuation_figure
from mrff.plots._common import SI_UNITS
from mrff.plots._experiment import experiment_errors_figure, experiment_inputs_figure, sweep_figure
from mrff.plots._paper import (
    feedforward_input_figure,
    frequency_response_figure,
    index_choice_figure,
    tracking_error_figure,
)

__all__ = [
    "SI_UNITS",
    "experiment_errors_figure",
    "experiment_inputs_figure",
    "feedforward_input_figure",
    "frequency_response_figure",
    "index_choice_figure",
    "multi_axis_error_figure",
    "preactuation_figure",
    "sweep_figure",
    "tracking_error_figure",
]
