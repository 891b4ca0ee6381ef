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


# ---- figures of the case study (``mrff reproduce``) --------------------------------------
__all__ += ["feedforward_input_figure", "index_choice_figure", "tracking_error_figure"]

# Titles of the stage's signals in mathtext; other names are shown as they are.
_TITLES = {"x_m": "$x_m$ (translation)", "theta_y": r"$\theta_y$ (pitch)"}

# SI prefixes for the linear axes: a 5 um error reads better as 5 than as 5e-6.
_PREFIXES = ((1.0, ""), (1e-3, "m"), (1e-6, "µ"), (1e-9, "n"), (1e-12, "p"), (1e-15, "f"))


def _prefixed(peak: float, unit: str) -> tuple[float, str]:
    """``(factor, unit label)`` such that ``peak / factor`` is at least 1 (or the smallest)."""
    if not unit:
        return 1.0, ""
    for factor, prefix in _PREFIXES:
        if peak >= factor:
            return factor, prefix + unit
    factor, prefix = _PREFIXES[-1]
    return factor, prefix + unit


def _error_series(result, reference) -> tuple[np.ndarray, np.ndarray]:
    """Instants (sample and intersample, in time order) and ``y_d - y`` there, ``(M, p)``."""
    times, outputs = np.asarray(result.times), np.asarray(result.outputs)
    if result.intersample_times is not None:
        times = np.concatenate([times, result.intersample_times])
        outputs = np.vstack([outputs, result.intersample_outputs])
    order = np.argsort(times, kind="stable")
    times, outputs = times[order], outputs[order]
    return times, np.asarray(reference(times)) - outputs


def _frame_errors(result, reference) -> tuple[np.ndarray, np.ndarray]:
    times = np.asarray(result.frame_times)
    return times, np.abs(np.asarray(reference(times)) - np.asarray(result.frame_outputs))


def tracking_error_figure(
    results: Mapping,
    reference,
    *,
    units: Mapping[str, str] | None = None,
    floor: float = 1e-21,
    title: str = "Tracking errors, feedback 0",
) -> Figure:
    """Tracking errors ``y_d - y`` of each output for several methods: the analog of the
    paper's Fig. 6, with a log-scale panel so that round-off-level errors are visible.

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Legend label to simulation (with an intersample grid, for the curves between the
        samples).
    reference : Reference
        The desired outputs.
    units : mapping, optional
        Signal name to unit (:data:`SI_UNITS` by default).
    floor : float
        ``|error|`` below this (exact zeros) is drawn at this value on the log panels.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        One column per output; top row the error on a linear axis (SI-prefixed unit), bottom
        row ``|error|`` on a log axis with markers at the frame instants ``t_0 + i T_f`` (where
        perfect tracking is claimed) and a dotted line at ``eps x stroke``, the round-off
        level of the output. The move is shaded.
    """
    units = dict(SI_UNITS if units is None else units)
    p = reference.n_outputs
    series = {label: _error_series(result, reference) for label, result in results.items()}
    figure = Figure(figsize=(5.4 * p, 7.2), layout="constrained")
    axes = figure.subplots(2, p, sharex=True, squeeze=False)
    stroke = np.abs(np.asarray(reference.final_value) - np.asarray(reference.initial_value))
    count = len(results)
    for j, name in enumerate(reference.names):
        unit = _unit(name, units)
        peak = max(float(np.abs(errors[:, j]).max()) for _, errors in series.values())
        factor, label = _prefixed(peak, unit)
        linear, logarithmic = axes[0, j], axes[1, j]
        for axis in (linear, logarithmic):
            axis.axvspan(reference.start * 1e3, reference.end * 1e3, color="0.93", zorder=0)
        # the first method on top: it is the proposed one and its errors are the smallest
        for index, (method, result) in reversed(list(enumerate(results.items()))):
            times, errors = series[method]
            color = f"C{index}"
            z = 2 + count - index
            linear.plot(
                times * 1e3, errors[:, j] / factor, color=color, lw=1.2, label=method, zorder=z
            )
            logarithmic.semilogy(
                times * 1e3, np.maximum(np.abs(errors[:, j]), floor), color=color, lw=0.8, zorder=z
            )
            frame_times, frame_errors = _frame_errors(result, reference)
            logarithmic.plot(
                frame_times * 1e3,
                np.maximum(frame_errors[:, j], floor),
                "o",
                ms=2.2,
                color=color,
                zorder=z + count,
            )
        if stroke[j] > 0:
            logarithmic.axhline(
                np.finfo(float).eps * stroke[j], color="0.3", ls=":", lw=1.0, zorder=1
            )
        linear.set_title(_TITLES.get(name, name), fontsize=11)
        linear.set_ylabel(f"error $y_d - y$ [{label}]" if label else "error $y_d - y$")
        logarithmic.set_ylabel(f"|error| [{unit}]" if unit else "|error|")
        logarithmic.set_ylim(bottom=floor / 3)
        logarithmic.set_xlabel("time [ms]")
        for axis in (linear, logarithmic):
            axis.grid(True, which="major", alpha=0.3)
    from matplotlib.lines import Line2D

    handles, labels = axes[0, 0].get_legend_handles_labels()
    axes[0, 0].legend(handles[::-1], labels[::-1], fontsize=8, loc="best")
    markers = [
        Line2D([], [], color="0.3", marker="o", ms=3, ls="none", label="at frame instants"),
        Line2D([], [], color="0.3", ls=":", label="ε × stroke (round-off)"),
        Line2D([], [], color="0.93", lw=6, label="move"),
    ]
    axes[1, 0].legend(handles=markers, fontsize=8, loc="center right")
    figure.suptitle(title, fontsize=12)
    return figure


def feedforward_input_figure(
    signals: Mapping,
    *,
    units: Mapping[str, str] | None = None,
    title: str = "Feedforward inputs",
) -> Figure:
    """The held inputs of several feedforward signals, one panel per input.

    Parameters
    ----------
    signals : mapping of str to FeedforwardSignal
        Legend label to signal; all with the same inputs.
    units : mapping, optional
        Signal name to unit (:data:`SI_UNITS` by default).
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        Staircases (the zero-order hold) against time in ms.
    """
    units = dict(SI_UNITS if units is None else units)
    first = next(iter(signals.values()))
    m = first.n_inputs
    figure = Figure(figsize=(7.8, 2.7 * m + 0.7), layout="constrained")
    axes = figure.subplots(m, 1, sharex=True, squeeze=False)[:, 0]
    # the first signal (the proposed method) drawn last, on top
    for index, (label, signal) in reversed(list(enumerate(signals.items()))):
        edges = (signal.start + np.arange(signal.n_samples + 1) * signal.T_u) * 1e3
        values = np.asarray(signal.values)
        for l in range(m):
            axes[l].stairs(
                values[:, l],
                edges,
                baseline=None,
                color=f"C{index}",
                lw=1.6 if index == 0 else 1.0,
                label=label,
            )
    for l, name in enumerate(first.input_names):
        unit = _unit(name, units)
        axes[l].set_ylabel(f"{name} [{unit}]" if unit else name)
        axes[l].grid(True, alpha=0.3)
        axes[l].axhline(0.0, color="0.5", lw=0.6)
    handles, labels = axes[0].get_legend_handles_labels()
    axes[0].legend(handles[::-1], labels[::-1], fontsize=8, loc="best")
    axes[-1].set_xlabel("time [ms]")
    figure.suptitle(title, fontsize=12)
    return figure


def index_choice_figure(
    results: Mapping,
    reference,
    *,
    annotations: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
    floor: float = 1e-21,
    title: str = "Proposed method for each admissible index choice",
) -> Figure:
    """Intersample behaviour of the proposed method for several index choices.

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Label of the choice (e.g. ``"(2, 2)"``) to its simulation, with an intersample grid.
    reference : Reference
    annotations : mapping of str to str, optional
        Extra text under each choice's label on the bar chart (a condition number).
    units : mapping, optional
        Signal name to unit (:data:`SI_UNITS` by default).
    floor : float
        Exact zeros are drawn at this value.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        One column per output: top, ``|error(t)|`` on a log axis for each choice; bottom,
        the max error at frame instants, at every ``T_u`` and on the intersample grid.
    """
    units = dict(SI_UNITS if units is None else units)
    annotations = {} if annotations is None else dict(annotations)
    p = reference.n_outputs
    figure = Figure(figsize=(5.4 * p, 7.2), layout="constrained")
    axes = figure.subplots(2, p, squeeze=False)
    labels = list(results)
    width = 0.26
    kinds = ("frame", "sample", "intersample")
    for j, name in enumerate(reference.names):
        unit = _unit(name, units)
        curves, bars = axes[0, j], axes[1, j]
        maxima = np.zeros((len(labels), 3))
        for index, label in enumerate(labels):
            result = results[label]
            times, errors = _error_series(result, reference)
            curves.semilogy(
                times * 1e3,
                np.maximum(np.abs(errors[:, j]), floor),
                color=f"C{index}",
                lw=0.7,
                label=label,
            )
            _, frame_errors = _frame_errors(result, reference)
            sample = np.abs(np.asarray(reference(result.times))[:, j] - result.outputs[:, j])
            maxima[index] = [frame_errors[:, j].max(), sample.max(), np.abs(errors[:, j]).max()]
        positions = np.arange(len(labels))
        for k, kind in enumerate(kinds):
            bars.bar(
                positions + (k - 1) * width,
                np.maximum(maxima[:, k], floor),
                width,
                color=f"C{k + 7}" if k else "0.45",
                label=f"max at {kind} instants" if kind != "intersample" else "max intersample",
            )
        bars.set_yscale("log")
        bars.set_ylim(bottom=floor / 3)
        bars.set_xticks(
            positions,
            [
                f"{label}\n{annotations[label]}" if label in annotations else label
                for label in labels
            ],
            fontsize=8,
        )
        bars.set_ylabel(f"max |error| [{unit}]" if unit else "max |error|")
        curves.set_ylabel(f"|error of {name}| [{unit}]" if unit else f"|error of {name}|")
        curves.set_xlabel("time [ms]")
        curves.set_ylim(bottom=floor / 3)
        curves.set_title(_TITLES.get(name, name), fontsize=11)
        for axis in (curves, bars):
            axis.grid(True, which="major", alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    figure.legend(
        handles,
        [f"indices {label}" for label in labels],
        loc="outside lower center",
        ncols=len(labels),
        fontsize=8,
    )
    axes[1, 0].legend(fontsize=8, loc="upper left")
    figure.suptitle(title, fontsize=12)
    return figure


# ---- feedback and model error (``mrff.experiment``) --------------------------------------
__all__ += ["experiment_errors_figure", "experiment_inputs_figure", "sweep_figure"]

_METHOD_LABELS = {
    "proposed": "proposed (MIMO multirate FF)",
    "conventional_1": "conventional 1 (SISO FF)",
    "conventional_2": "conventional 2 (SISO FF + precompensator)",
}


def _method_label(method: str) -> str:
    return _METHOD_LABELS.get(method, method)


def experiment_errors_figure(
    result, *, units: Mapping[str, str] | None = None, floor: float = 1e-21
) -> Figure:
    """Tracking errors with PID feedback on a perturbed plant: the analog of Fig. 7.

    Parameters
    ----------
    result : mrff.experiment.ExperimentResult
    units : mapping, optional
        Signal name to unit (:data:`SI_UNITS` by default).
    floor : float
        Exact zeros are drawn at this value on the log panels.

    Returns
    -------
    matplotlib.figure.Figure
        One column per output. Top: ``y_d - y`` with feedback, linear (SI-prefixed unit).
        Bottom: ``|y_d - y|`` on a log axis, with feedback (solid) and with the feedforward
        alone on the same plant (dashed). The move is shaded; the perturbation is in the
        title.
    """
    units = dict(SI_UNITS if units is None else units)
    reference = result.reference
    p = reference.n_outputs
    figure = Figure(figsize=(5.4 * p, 7.2), layout="constrained")
    axes = figure.subplots(2, p, sharex=True, squeeze=False)
    loops = result.closed_loop
    for j, name in enumerate(reference.names):
        unit = _unit(name, units)
        peak = max(float(np.abs(loop.errors[:, j]).max()) for loop in loops.values())
        factor, label = _prefixed(peak, unit)
        linear, logarithmic = axes[0, j], axes[1, j]
        for axis in (linear, logarithmic):
            axis.axvspan(reference.start * 1e3, reference.end * 1e3, color="0.93", zorder=0)
        for index, (method, loop) in enumerate(loops.items()):
            color = f"C{index}"
            times = np.asarray(loop.times) * 1e3
            linear.plot(
                times, loop.errors[:, j] / factor, color=color, lw=1.2, label=_method_label(method)
            )
            logarithmic.semilogy(
                times, np.maximum(np.abs(loop.errors[:, j]), floor), color=color, lw=1.0
            )
            alone = result.feedforward_only[method]
            alone_errors = np.asarray(reference(alone.times))[:, j] - alone.outputs[:, j]
            logarithmic.semilogy(
                np.asarray(alone.times) * 1e3,
                np.maximum(np.abs(alone_errors), floor),
                color=color,
                lw=0.8,
                ls="--",
                alpha=0.8,
            )
        linear.set_title(_TITLES.get(name, name), fontsize=11)
        linear.set_ylabel(f"error $y_d - y$ [{label}]" if label else "error $y_d - y$")
        logarithmic.set_ylabel(f"|error| [{unit}]" if unit else "|error|")
        logarithmic.set_xlabel("time [ms]")
        # model error dominates here: show six decades below the largest error, not round-off
        logarithmic.set_ylim(bottom=max(floor, 1e-6 * peak))
        for axis in (linear, logarithmic):
            axis.grid(True, which="major", alpha=0.3)
    from matplotlib.lines import Line2D

    axes[0, 0].legend(fontsize=8, loc="best")
    styles = [
        Line2D([], [], color="0.3", lw=1.0, label="with PID feedback"),
        Line2D([], [], color="0.3", lw=0.8, ls="--", label="feedforward only"),
    ]
    axes[1, 0].legend(handles=styles, fontsize=8, loc="lower right")
    # one line per kind of model error, so the title stays inside the figure
    text = result.perturbation.describe().replace("; ", "\n")
    figure.suptitle(
        f"Tracking errors with {result.controller.pole_hz:g} Hz PID feedback on a perturbed "
        f"plant\n{text}",
        fontsize=9,
    )
    return figure


def experiment_inputs_figure(result, *, units: Mapping[str, str] | None = None) -> Figure:
    """Plant inputs in the feedback experiment: the total ``u`` and its feedback part.

    Parameters
    ----------
    result : mrff.experiment.ExperimentResult
    units : mapping, optional

    Returns
    -------
    matplotlib.figure.Figure
        One row per input; left the total held input ``u_ff + u_fb``, right ``u_fb``.
    """
    units = dict(SI_UNITS if units is None else units)
    loops = result.closed_loop
    first = next(iter(loops.values()))
    names = first.simulation.input_names
    m = len(names)
    figure = Figure(figsize=(10.0, 2.7 * m + 0.7), layout="constrained")
    axes = figure.subplots(m, 2, sharex=True, squeeze=False)
    for index, (method, loop) in enumerate(loops.items()):
        times = np.asarray(loop.times) * 1e3
        for l in range(m):
            axes[l, 0].stairs(
                loop.inputs[:, l],
                times,
                baseline=None,
                color=f"C{index}",
                lw=1.1,
                label=_method_label(method),
            )
            axes[l, 1].stairs(loop.feedback[:, l], times, baseline=None, color=f"C{index}", lw=1.1)
    for l, name in enumerate(names):
        unit = _unit(name, units)
        axes[l, 0].set_ylabel(f"{name} [{unit}]" if unit else name)
        axes[l, 1].set_ylabel(f"feedback part of {name} [{unit}]" if unit else name)
        for axis in axes[l]:
            axis.grid(True, alpha=0.3)
            axis.axhline(0.0, color="0.5", lw=0.6)
    axes[0, 0].set_title("total input $u_{ff} + u_{fb}$", fontsize=10)
    axes[0, 1].set_title("feedback $u_{fb}$", fontsize=10)
    axes[0, 0].legend(fontsize=8, loc="best")
    for axis in axes[-1]:
        axis.set_xlabel("time [ms]")
    figure.suptitle("Inputs with PID feedback on the perturbed plant", fontsize=12)
    return figure


def sweep_figure(sweep, *, units: Mapping[str, str] | None = None) -> Figure:
    """Distribution of the peak tracking error per method over a Monte-Carlo sweep.

    Parameters
    ----------
    sweep : mrff.experiment.SweepResult
    units : mapping, optional

    Returns
    -------
    matplotlib.figure.Figure
        One panel per output: a box plot per method of the peak ``|y_d - y|`` at every
        ``T_u`` with feedback (whiskers at the 5th and 95th percentiles), every sample drawn
        as a dot, on a log axis.
    """
    from mrff.experiment import METHODS

    units = dict(SI_UNITS if units is None else units)
    p = len(sweep.output_names)
    figure = Figure(figsize=(4.8 * p, 4.6), layout="constrained")
    axes = figure.subplots(1, p, squeeze=False)[0]
    positions = np.arange(1, len(METHODS) + 1)
    # deterministic horizontal jitter for the dots
    jitter = (np.arange(sweep.samples) % 17 - 8) / 8 * 0.12
    for j, name in enumerate(sweep.output_names):
        axis = axes[j]
        data = [sweep.sample[:, index, j] for index in range(len(METHODS))]
        boxes = axis.boxplot(
            data,
            positions=positions,
            whis=(5, 95),
            widths=0.5,
            showfliers=False,
            patch_artist=True,
            medianprops={"color": "black"},
        )
        for index, box in enumerate(boxes["boxes"]):
            box.set_facecolor(f"C{index}")
            box.set_alpha(0.35)
        for index, values in enumerate(data):
            axis.plot(positions[index] + jitter, values, ".", ms=2.5, color=f"C{index}", alpha=0.6)
        axis.set_yscale("log")
        axis.set_xticks(positions, ["proposed", "conv. 1", "conv. 2"])
        unit = _unit(name, units)
        axis.set_ylabel(f"peak |error of {name}| [{unit}]" if unit else f"peak |error of {name}|")
        axis.set_title(name, fontsize=11)
        axis.grid(True, which="major", axis="y", alpha=0.3)
    figure.suptitle(
        f"Peak tracking error with PID feedback, {sweep.samples} plants with parameter "
        f"errors uniform ±{100 * sweep.spread:g}% (seed {sweep.seed})",
        fontsize=10,
    )
    return figure


# ---- beyond the paper: 6 DOF and unstable zeros --------------------------------------------
__all__ += ["multi_axis_error_figure", "preactuation_figure"]

SI_UNITS.update(
    {
        **{name: "m" for name in ("y_m", "z_m")},
        **{name: "rad" for name in ("theta_x", "theta_z")},
        **{name: "N" for name in ("f_y", "f_z")},
        **{name: "N m" for name in ("tau_x", "tau_z")},
    }
)


def _between_frames(result, reference) -> tuple[np.ndarray, np.ndarray]:
    """Like :func:`_error_series` without the frame instants: the envelope of the error
    between them (with the frame instants the curve is a comb down to round-off)."""
    times, outputs = np.asarray(result.times), np.asarray(result.outputs)
    keep = np.arange(times.size) % result.samples_per_frame != 0
    times, outputs = times[keep], outputs[keep]
    if result.intersample_times is not None:
        times = np.concatenate([times, result.intersample_times])
        outputs = np.vstack([outputs, result.intersample_outputs])
    order = np.argsort(times, kind="stable")
    times, outputs = times[order], outputs[order]
    return times, np.asarray(reference(times)) - outputs


def multi_axis_error_figure(
    results: Mapping,
    reference,
    *,
    columns: int = 3,
    units: Mapping[str, str] | None = None,
    floor: float = 1e-21,
    title: str = "Tracking errors",
) -> Figure:
    """``|y_d - y|`` of many outputs on log axes, one panel per output, several methods.

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Legend label to simulation (with an intersample grid, for the curves between
        samples).
    reference : Reference
    columns : int
        Panels per row.
    units : mapping, optional
        Signal name to unit (:data:`SI_UNITS` by default).
    floor : float
        Exact zeros are drawn at this value.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        Curves through the instants between frames, dots at the frame instants (where
        perfect tracking is claimed), a dotted line at ``eps x stroke`` (round-off), the
        move shaded.
    """
    from matplotlib.lines import Line2D

    units = dict(SI_UNITS if units is None else units)
    p = reference.n_outputs
    rows = -(-p // columns)
    figure = Figure(figsize=(4.2 * columns, 3.0 * rows + 1.0), layout="constrained")
    axes = figure.subplots(rows, columns, sharex=True, sharey=True, squeeze=False)
    stroke = np.abs(np.asarray(reference.final_value) - np.asarray(reference.initial_value))
    series = {label: _between_frames(result, reference) for label, result in results.items()}
    top = max(float(np.abs(errors).max()) for _, errors in series.values())
    for j, name in enumerate(reference.names):
        axis = axes[j // columns, j % columns]
        axis.axvspan(reference.start * 1e3, reference.end * 1e3, color="0.93", zorder=0)
        for index, (label, result) in enumerate(results.items()):
            times, errors = series[label]
            color = f"C{index}"
            axis.semilogy(times * 1e3, np.maximum(np.abs(errors[:, j]), floor), color=color, lw=0.8)
            frame_times, frame_errors = _frame_errors(result, reference)
            axis.plot(
                frame_times * 1e3, np.maximum(frame_errors[:, j], floor), "o", ms=2, color=color
            )
        if stroke[j] > 0:
            axis.axhline(np.finfo(float).eps * stroke[j], color="0.3", ls=":", lw=1.0)
        unit = _unit(name, units)
        axis.set_title(f"{name} [{unit}]" if unit else name, fontsize=10)
        axis.set_ylim(floor / 3, 3 * max(top, floor))
        axis.grid(True, which="major", alpha=0.3)
    for j in range(p, rows * columns):
        axes[j // columns, j % columns].set_visible(False)
    for axis in axes[-1]:
        axis.set_xlabel("time [ms]")
    for axis in axes[:, 0]:
        axis.set_ylabel("|error|")
    handles = [Line2D([], [], color=f"C{i}", lw=1.2, label=text) for i, text in enumerate(results)]
    handles += [
        Line2D([], [], color="0.3", marker="o", ms=3, ls="none", label="at frame instants"),
        Line2D([], [], color="0.3", ls=":", label="ε × stroke (round-off)"),
    ]
    figure.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8)
    figure.suptitle(title, fontsize=11)
    return figure


def preactuation_figure(
    result,
    reference,
    *,
    preactuation_start: float,
    comparison=None,
    comparison_label: str = "without preactuation",
    units: Mapping[str, str] | None = None,
    floor: float = 1e-21,
    title: str = "Preactuation perfect tracking",
) -> Figure:
    """Outputs, held inputs and ``|error|`` of a preactuated feedforward, with the
    preactuation shaded.

    Parameters
    ----------
    result : SimulationResult
        The preactuated run (starting before the reference, with an intersample grid).
    reference : Reference
    preactuation_start : float
        Where the input starts, s (before ``reference.start``).
    comparison : SimulationResult, optional
        A run to draw in the error panel only (e.g. without preactuation).
    comparison_label : str
    units : mapping, optional
    floor : float
        Exact zeros are drawn at this value on the log panel.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
        Top: ``y_d`` and ``y`` (SI-prefixed). Middle: one panel per input, the held
        values, and ``|u|`` of all inputs on a log axis (the preactuation grows
        exponentially towards the move). Bottom: ``|y_d - y|`` on a log axis between the
        frame instants, dots at the frame instants. The
        preactuation (input before the reference moves) is shaded orange, the move grey.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    units = dict(SI_UNITS if units is None else units)
    m = result.inputs.shape[1]
    p = reference.n_outputs
    ratios = [1.3] + [1.0] * m + [1.0, 1.3]
    figure = Figure(figsize=(8.6, 1.9 * len(ratios) + 0.8), layout="constrained")
    axes = figure.subplots(len(ratios), 1, sharex=True, height_ratios=ratios)
    for axis in axes:
        axis.axvspan(preactuation_start * 1e3, reference.start * 1e3, color="C1", alpha=0.15)
        axis.axvspan(reference.start * 1e3, reference.end * 1e3, color="0.9")
        axis.grid(True, alpha=0.3)
    times = np.asarray(result.times)
    outputs = np.asarray(result.outputs)
    desired = np.asarray(reference(times))
    top = axes[0]
    for j, name in enumerate(reference.names):
        unit = _unit(name, units)
        factor, label = _prefixed(float(np.abs(desired[:, j]).max()), unit)
        top.plot(times * 1e3, desired[:, j] / factor, color=f"C{j}", lw=2.4, alpha=0.35)
        top.plot(
            times * 1e3, outputs[:, j] / factor, color=f"C{j}", lw=1.0, label=f"{name} [{label}]"
        )
    top.set_ylabel("output")
    top.legend(fontsize=8, loc="upper left", title="thick: $y_d$, thin: $y$", title_fontsize=8)
    edges = times * 1e3
    inputs = np.asarray(result.inputs)
    magnitude = axes[1 + m]
    for l, name in enumerate(result.input_names):
        axis = axes[1 + l]
        axis.stairs(inputs[:, l], edges, baseline=None, color=f"C{3 + l}", lw=1.0)
        axis.axhline(0.0, color="0.5", lw=0.6)
        unit = _unit(name, units)
        axis.set_ylabel(f"{name} [{unit}]" if unit else name)
        magnitude.stairs(
            np.maximum(np.abs(inputs[:, l]), floor),
            edges,
            baseline=None,
            color=f"C{3 + l}",
            lw=1.0,
            label=name,
        )
    magnitude.set_yscale("log")
    peak_input = float(np.abs(inputs).max())
    # twelve decades: the backward-growing preactuation is a straight line here
    magnitude.set_ylim(peak_input * 1e-12, peak_input * 3)
    magnitude.set_ylabel("|input| (log)")
    magnitude.legend(fontsize=8, loc="upper left")
    bottom = axes[-1]
    series = [(result, "C0", "with preactuation", "-")]
    if comparison is not None:
        series.append((comparison, "0.45", comparison_label, "--"))
    for run, color, _, style in series:
        instants, errors = _between_frames(run, reference)
        frame_times, frame_errors = _frame_errors(run, reference)
        for j in range(p):
            bottom.semilogy(
                instants * 1e3,
                np.maximum(np.abs(errors[:, j]), floor),
                color=color,
                lw=0.8,
                ls=style,
                alpha=1.0 if j == 0 else 0.6,
            )
            bottom.plot(
                frame_times * 1e3, np.maximum(frame_errors[:, j], floor), "o", ms=1.8, color=color
            )
    bottom.set_ylim(bottom=floor / 3)
    output_units = {_unit(name, units) for name in reference.names}
    unit = output_units.pop() if len(output_units) == 1 else "SI"
    bottom.set_ylabel(f"|error| [{unit}]")
    bottom.set_xlabel("time [ms]")
    handles = [Line2D([], [], color=c, ls=s, label=lab) for _, c, lab, s in series]
    handles += [
        Line2D([], [], color="0.3", marker="o", ms=3, ls="none", label="at frame instants"),
        Patch(color="C1", alpha=0.3, label="preactuation"),
        Patch(color="0.9", label="move"),
    ]
    bottom.legend(handles=handles, fontsize=8, loc="center left")
    figure.suptitle(title, fontsize=11)
    return figure
