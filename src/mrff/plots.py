"""Figures. This is the only module of mrff that imports matplotlib.

Every function returns a ``matplotlib.figure.Figure`` built without pyplot's global state
(so it works headless and in threads); save it with ``figure.savefig(path)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from mrff.plant import as_plant

__all__ = ["SI_UNITS", "frequency_response_figure"]

# Units of the signals of the models that ship with mrff, for axis labels.
SI_UNITS: dict[str, str] = {
    "x_m": "m",
    "x_g1": "m",
    "theta_y": "rad",
    "f_x": "N",
    "tau_y": "N m",
}


def _unit(name: str, units: Mapping[str, str]) -> str:
    return units.get(name, "")


def _response(plant, frequencies_hz: np.ndarray) -> np.ndarray:
    """Complex frequency response, shape ``(p, m, len(f))``, by solves (no transfer
    function polynomials)."""
    A = np.asarray(plant.A)
    B = np.asarray(plant.B)
    C = np.asarray(plant.C)
    D = np.asarray(plant.D)
    n = A.shape[0]
    response = np.empty((C.shape[0], B.shape[1], frequencies_hz.size), dtype=complex)
    for index, s in enumerate(2j * np.pi * frequencies_hz):
        response[:, :, index] = C @ np.linalg.solve(s * np.eye(n) - A, B) + D
    return response


def frequency_response_figure(
    plant,
    nominal: Sequence | None = None,
    *,
    frequencies=None,
    units: Mapping[str, str] | None = None,
    labels: tuple[str, str] = ("$G_4$", "$G_2$"),
) -> Figure:
    """Magnitude and phase of every channel of a MIMO plant, beside SISO nominal models
    on the diagonal: the analog of the paper's Fig. 4.

    Parameters
    ----------
    plant : plant
        The MIMO model (``TwoDofStage().plant()`` for Fig. 4).
    nominal : sequence of plants, optional
        One SISO model per diagonal channel (``TwoDofStage().siso_nominal()``).
    frequencies : array_like, optional
        Frequencies in Hz; 1 Hz to 10 kHz by default.
    units : mapping, optional
        Signal name to unit, for the axis labels (:data:`SI_UNITS` by default).
    labels : tuple of str
        Legend entries of the MIMO and the nominal model.

    Returns
    -------
    matplotlib.figure.Figure
        A grid with one column per input and, per output, a magnitude row (dB) above a
        phase row (deg).
    """
    mimo = as_plant(plant)
    units = dict(SI_UNITS if units is None else units)
    frequencies = np.logspace(0, 4, 600) if frequencies is None else np.asarray(frequencies, float)
    response = _response(mimo, frequencies)
    p, m = response.shape[:2]
    nominal_responses = None
    if nominal is not None:
        nominal_responses = [_response(as_plant(model), frequencies)[0, 0] for model in nominal]
    figure = Figure(figsize=(4.2 * m, 3.0 * p + 0.6), layout="constrained")
    axes = figure.subplots(2 * p, m, sharex=True, squeeze=False)
    for row in range(p):
        for column in range(m):
            magnitude_axis = axes[2 * row, column]
            phase_axis = axes[2 * row + 1, column]
            curves = [(response[row, column], labels[0], "C0", "-")]
            if nominal_responses is not None and row == column and row < len(nominal_responses):
                curves.append((nominal_responses[row], labels[1], "C1", "--"))
            for values, label, color, style in curves:
                magnitude_axis.semilogx(
                    frequencies, 20 * np.log10(np.abs(values)), style, color=color, label=label
                )
                phase_axis.semilogx(
                    frequencies, np.degrees(np.unwrap(np.angle(values))), style, color=color
                )
            output_name, input_name = mimo.output_labels[row], mimo.input_labels[column]
            unit_out, unit_in = _unit(output_name, units), _unit(input_name, units)
            gain_unit = f" [dB re {unit_out}/{unit_in}]" if unit_out and unit_in else " [dB]"
            magnitude_axis.set_title(f"{output_name} / {input_name}", fontsize=10)
            magnitude_axis.set_ylabel("magnitude" + gain_unit, fontsize=8)
            phase_axis.set_ylabel("phase [deg]", fontsize=8)
            magnitude_axis.grid(True, which="both", alpha=0.3)
            phase_axis.grid(True, which="both", alpha=0.3)
            if row == 0 and column == 0:
                magnitude_axis.legend(fontsize=8)
    for column in range(m):
        axes[-1, column].set_xlabel("frequency [Hz]")
    figure.suptitle("Frequency responses of the plant", fontsize=11)
    return figure
