"""Why the conventional methods miss perfect tracking: counterfactual variants and zeros.

Each :class:`ErrorBreakdown` variant removes one error source of conventional method 1 or
2 (the G_2 model mismatch, the coupling, the discretization of the precompensator); the
discretization zeros of the stage and the Tustin scaling order complete the picture.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg

from mrff.conventional import (
    decoupled_feedforward,
    decoupled_plant,
    diagonal_elements,
    precompensated_feedforward,
)
from mrff.plant import balanced_realization, plant_matrices, zoh_matrices
from mrff.simulate import TrackingErrors, simulate, tracking_errors

__all__ = ["ErrorBreakdown"]


@dataclass(frozen=True)
class ErrorBreakdown:
    """A counterfactual variant of a conventional method that removes one error source.

    Attributes
    ----------
    method : str
        ``"conventional_1"`` or ``"conventional_2"``.
    name : str
        Key of the variant (``"as_in_paper"``, ``"model_mismatch_only"``, ...).
    description : str
        What was changed.
    feedforward_model : str
        The SISO models the feedforward was designed on (``"G_2"`` or ``"g_ii"``).
    simulated_plant : str
        What it was simulated on.
    errors : TrackingErrors
        Frame errors are at the frame instants of the SISO design used.
    samples_per_frame : int
    """

    method: str
    name: str
    description: str
    feedforward_model: str
    simulated_plant: str
    errors: TrackingErrors
    samples_per_frame: int

    def as_dict(self) -> dict:
        return {
            "method": self.method,
            "variant": self.name,
            "description": self.description,
            "feedforward_model": self.feedforward_model,
            "simulated_plant": self.simulated_plant,
            "samples_per_frame": self.samples_per_frame,
            "errors": self.errors.as_dict(),
        }


def _block_diagonal(models: Sequence) -> control.StateSpace:
    """``diag(g_11, ..., g_mm)`` as one plant: the stage with its couplings removed."""
    matrices = [plant_matrices(model) for model in models]
    return control.ss(
        scipy.linalg.block_diag(*(M[0] for M in matrices)),
        scipy.linalg.block_diag(*(M[1] for M in matrices)),
        scipy.linalg.block_diag(*(M[2] for M in matrices)),
        scipy.linalg.block_diag(*(M[3] for M in matrices)),
        inputs=[model.input_labels[0] for model in models],
        outputs=[model.output_labels[0] for model in models],
        name="diagonal_of_plant",
    )


def _discrete_zeros(Phi, Gamma, C, D) -> np.ndarray:
    """Finite zeros of a square discrete system: generalized eigenvalues of the Rosenbrock
    pencil ``[[Phi - z I, Gamma], [C, D]]``, sorted by modulus."""
    n, m = Gamma.shape
    pencil = np.block([[Phi, Gamma], [C, D]])
    weight = scipy.linalg.block_diag(np.eye(n), np.zeros((m, m)))
    values = scipy.linalg.eigvals(pencil, weight)
    finite = values[np.isfinite(values) & (np.abs(values) < 1e8)]
    return finite[np.argsort(np.abs(finite))]


def _zeros_report(plant, T_u: float) -> dict:
    A, B, C, D = plant_matrices(plant)
    Phi, Gamma = zoh_matrices(A, B, T_u)
    result = {"plant": _complex_list(_discrete_zeros(Phi, Gamma, C, D))}
    for i, name in enumerate(plant.output_labels):
        zeros = _discrete_zeros(Phi, Gamma[:, [i]], C[[i]], D[[i]][:, [i]])
        result[f"g_{i + 1}{i + 1} ({name})"] = _complex_list(zeros)
    return result


def _complex_list(values: np.ndarray) -> list[dict[str, float]]:
    return [{"real": float(v.real), "imag": float(v.imag), "abs": float(abs(v))} for v in values]


def _tustin_pole_modulus(plant, T_u: float) -> float:
    from mrff.conventional import decoupling_precompensator

    A_k = plant_matrices(decoupling_precompensator(plant))[0]
    # Tustin maps s to (1 + s T/2) / (1 - s T/2)
    poles = np.linalg.eigvals(A_k)
    return float(np.max(np.abs((1 + poles * T_u / 2) / (1 - poles * T_u / 2))))


def _tustin_scaling(plant, reference, options) -> dict:
    """Method 2's Tustin-only error at ``T_u`` and ``T_u / 2``: how fast it vanishes."""
    exact = [balanced_realization(element).plant for element in diagonal_elements(plant)]
    errors = []
    for T in (options.T_u, options.T_u / 2):
        signal = precompensated_feedforward(
            plant, exact, reference, T_u=T, duration=options.duration
        )
        errors.append(tracking_errors(simulate(plant, signal), reference).frame)
    names = list(plant.output_labels)
    order = {
        name: float(np.log2(errors[0][j] / errors[1][j])) if errors[1][j] > 0 else None
        for j, name in enumerate(names)
    }
    return {
        "T_u": [options.T_u, options.T_u / 2],
        "frame": {name: [float(e[j]) for e in errors] for j, name in enumerate(names)},
        "order": order,
    }


def _breakdown(plant, nominal, reference, methods, options) -> tuple[ErrorBreakdown, ...]:
    T_u, duration, q = options.T_u, options.duration, options.intersample
    names = plant.input_labels
    elements = diagonal_elements(plant)
    # the exact g_ii, designed in their own balanced realizations (physical: cond ~1e10)
    exact = [balanced_realization(element).plant for element in elements]
    diagonal = _block_diagonal(elements)
    ideal = decoupled_plant(plant)
    g2_input = methods["conventional_1"].signal
    exact_input = decoupled_feedforward(
        exact, reference, T_u=T_u, duration=duration, input_names=names
    )

    def entry(method, name, description, model, simulated, sim_plant, signal):
        errors = tracking_errors(simulate(sim_plant, signal, intersample=q), reference)
        return ErrorBreakdown(
            method, name, description, model, simulated, errors, signal.samples_per_frame
        )

    def through(discretization):
        return precompensated_feedforward(
            plant, exact, reference, T_u=T_u, duration=duration, discretization=discretization
        )

    paper_1 = methods["conventional_1"]
    paper_2 = methods["conventional_2"]
    return (
        ErrorBreakdown(
            "conventional_1",
            "as_in_paper",
            "SISO feedforward on G_2, applied to the coupled plant",
            "G_2",
            "plant",
            paper_1.errors,
            paper_1.signal.samples_per_frame,
        ),
        entry(
            "conventional_1",
            "model_mismatch_only",
            "SISO feedforward on G_2, applied to diag(g_11, g_22) (couplings removed)",
            "G_2",
            "diag(g_ii)",
            diagonal,
            g2_input,
        ),
        entry(
            "conventional_1",
            "coupling_only",
            "SISO feedforward on the exact 4th-order g_ii, applied to the coupled plant",
            "g_ii",
            "plant",
            plant,
            exact_input,
        ),
        entry(
            "conventional_1",
            "neither",
            "SISO feedforward on the exact g_ii, applied to diag(g_11, g_22) (check)",
            "g_ii",
            "diag(g_ii)",
            diagonal,
            exact_input,
        ),
        ErrorBreakdown(
            "conventional_2",
            "as_in_paper",
            "SISO feedforward on G_2 through the Tustin-discretized precompensator",
            "G_2",
            "plant",
            paper_2.errors,
            paper_2.signal.samples_per_frame,
        ),
        entry(
            "conventional_2",
            "model_mismatch_only",
            "SISO feedforward on G_2 through the exact continuous precompensator",
            "G_2",
            "P K (continuous K)",
            ideal,
            g2_input,
        ),
        entry(
            "conventional_2",
            "tustin_only",
            "SISO feedforward on the exact g_ii through the Tustin precompensator",
            "g_ii",
            "plant",
            plant,
            through("tustin"),
        ),
        entry(
            "conventional_2",
            "zoh_precompensator_only",
            "SISO feedforward on the exact g_ii through a ZOH-discretized precompensator",
            "g_ii",
            "plant",
            plant,
            through("zoh"),
        ),
        entry(
            "conventional_2",
            "neither",
            "SISO feedforward on the exact g_ii through the exact continuous precompensator "
            "(check)",
            "g_ii",
            "P K (continuous K)",
            ideal,
            exact_input,
        ),
    )
