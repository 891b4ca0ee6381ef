"""Published benchmark plants, typed in exactly the realization their sources print.

Each :class:`PublishedPlant` holds ``(A, B, C)`` as the source gives them (``D = 0``: every
plant here is strictly proper), the citation, the expected properties (state and input
counts, the number of stable and unstable invariant zeros, computed independently with
python-control/slycot when the catalogue was written) and a feedforward test case: the fast
period ``T_u``, a rest-to-rest reference stroke per output, its duration and polynomial
order (odd, ``2k + 1`` with ``k >= r_max``, ``r_max`` the largest relative degree, so that
``y_d`` has every derivative the inverse needs).

Most plants come from COMPleib (F. Leibfritz, "COMPleib: COnstrained Matrix-optimization
Problem library - a collection of test examples for nonlinear semidefinite programs, control
system design and related problems", Tech. report, Univ. Trier, 2004; ``COMPleib.m``
version 1.1, 09.03.2005), where a plant is ``x' = A x + B1 w + B u``, ``y = C x + D21 w``:
the control plant ``u -> y`` used here is ``(A, B, C)``, strictly proper. The names are
COMPleib's. The catalogue never re-realizes, balances or rounds a matrix: numbers are the
source's digits, so badly scaled realizations stay badly scaled (that is the point).

A square plant is needed (``m = p``). Where a source measures more outputs than it has
inputs, the plant's ``output_rows`` name the rows of the published ``C`` kept, and
``outputs_note`` says why; ``(A, B)`` are always as published.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg

from mrff.errors import ParameterError
from mrff.reference import Reference, point_to_point

__all__ = ["PUBLISHED_PLANTS", "PublishedPlant", "published_plant"]


def _frozen(rows) -> np.ndarray:
    matrix = np.array(rows, dtype=float)
    matrix.setflags(write=False)
    return matrix


@dataclass(frozen=True)
class PublishedPlant:
    """One benchmark plant in its published realization, with a feedforward test case.

    Attributes
    ----------
    name : str
        Short name (COMPleib's where it comes from COMPleib).
    title : str
        What the plant is.
    source : str
        Full citation: authors, title, year, and the page, table, equation or benchmark
        name where the matrices are printed.
    A, B, C : ndarray of shapes (n, n), (n, m), (m, n)
        The realization as published (``C`` restricted to ``output_rows``).
    T_u : float
        Fast (input hold) period in s for the multirate design.
    stroke : float
        Rest-to-rest move of every output, in the output's own unit.
    duration : float
        Length of the move in s (a power of two: polynomial breakpoints are exact).
    order : int
        Odd polynomial order of the point-to-point reference.
    stable_zeros, unstable_zeros : int
        Number of invariant zeros with ``Re z < 0`` and ``Re z > 0``, computed
        independently (python-control's ``zeros`` through slycot) on the published
        matrices.
    relative_degree : int
        The largest relative degree over the outputs (``min k: C_i A^(k-1) B != 0``).
    output_rows : tuple of int or None
        Rows of the published ``C`` kept (None: all of them).
    outputs_note : str
        Why those rows (empty when all are kept).
    """

    name: str
    title: str
    source: str
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    C: np.ndarray = field(repr=False)
    T_u: float
    stroke: float
    duration: float
    order: int
    stable_zeros: int
    unstable_zeros: int
    relative_degree: int
    output_rows: tuple[int, ...] | None = None
    outputs_note: str = ""

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    def plant(self) -> control.StateSpace:
        """The plant ``(A, B, C, 0)`` as a continuous-time python-control ``StateSpace``."""
        m = self.n_inputs
        return control.ss(np.array(self.A), np.array(self.B), np.array(self.C), np.zeros((m, m)))

    def reference(self) -> Reference:
        """Rest-to-rest move of ``stroke`` on every output over ``duration`` s."""
        return point_to_point([self.stroke] * self.n_inputs, self.duration, order=self.order)


def _published(name, title, source, A, B, C, *, output_rows=None, outputs_note="", **case):
    C = np.array(C, dtype=float)
    if output_rows is not None:
        C = C[list(output_rows)]
    return PublishedPlant(
        name=name,
        title=title,
        source=source,
        A=_frozen(A),
        B=_frozen(B),
        C=_frozen(C),
        output_rows=None if output_rows is None else tuple(output_rows),
        outputs_note=outputs_note,
        **case,
    )


_COMPLEIB = "F. Leibfritz, COMPleib 1.1 (COMPleib.m, 2005), example"


# ---- the HDD benchmark -------------------------------------------------------------------
def _hdd_benchmark() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The full-order seek model of the HDD benchmark problem, as ``SetPlantModel.m`` forms it.

    ``make_plant`` sums one ``ss([0 1; -wn^2 -2 zeta wn], [0; gain], [1 0], 0)`` per mode
    (MATLAB's ``+`` of state-space models: block-diagonal ``A``, stacked ``B``, joined
    ``C``); ``Pf = (1/Tp) * PfMech * Kg`` scales ``C`` by ``1/Tp`` and ``B`` by ``Kg``;
    seek mode sets the first mode to a rigid body (``Fn = 0, zeta = 0, gain = 1``).
    """
    track_pitch = 2.54e-7  # Tp [m], 100 kTPI
    input_gain = 0.9512 / 1e-3  # Kg = Kf / m [m/(s^2 A)]
    frequencies = [0.0, 4100, 8200, 12300, 16400, 3000, 5000]  # MechFn0 [Hz], seek mode
    dampings = [0.0, 0.02, 0.02, 0.02, 0.02, 0.005, 0.001]  # MechZeta0
    gains = [1.0, -1.0, 1.0, -1.0, 1.0, 0.01, 0.03]  # MechGain0
    blocks, inputs, outputs = [], [], []
    for frequency, damping, gain in zip(frequencies, dampings, gains, strict=True):
        omega = 2 * math.pi * frequency
        blocks.append([[0.0, 1.0], [-(omega**2), -2 * damping * omega]])
        inputs.extend([[0.0], [gain * input_gain]])
        outputs.extend([1.0 / track_pitch, 0.0])
    return scipy.linalg.block_diag(*blocks), np.array(inputs), np.array([outputs])


# ---- lightly damped mass-spring chains (Wie-Bernstein type), before COMPleib's augmentation
def _mass_spring_chain(masses: int) -> tuple[list, list, list]:
    """COMPleib ROC9 (two masses) / ROC8 (three masses) plant part, spring constant k = 1.

    State ``(x1, v1, x2, v2[, x3, v3])``, force on mass 1, position of the last mass
    measured, exactly as the ``A``, ``B``, ``C`` typed in COMPleib before its controller
    augmentation (``nc`` extra states).
    """
    k = 1.0
    if masses == 2:
        A = [[0, 1, 0, 0], [-k, 0, k, 0], [0, 0, 0, 1], [k, 0, -k, 0]]
        return A, [[0], [1], [0], [0]], [[0, 0, 1, 0]]
    A = [
        [0, 1, 0, 0, 0, 0],
        [-k, 0, k, 0, 0, 0],
        [0, 0, 0, 1, 0, 0],
        [k, 0, -2 * k, 0, k, 0],
        [0, 0, 0, 0, 0, 1],
        [0, 0, k, 0, -k, 0],
    ]
    return A, [[0], [1], [0], [0], [0], [0]], [[0, 0, 0, 0, 1, 0]]


# ---- the helicopter of Skogestad & Postlethwaite (COMPleib HE4) ----------------------------
_HE4_A_LEFT = [
    [0, 0, 0, 0.99857378005981],
    [0, 0, 1.00000000000000, -0.00318221934140],
    [0, 0, -11.57049560546880, -2.54463768005371],
    [0, 0, 0.43935656547546, -1.99818229675293],
    [0, 0, -2.04089546203613, -0.45899915695190],
    [-32.10360717773440, 0, -0.50335502624512, 2.29785919189453],
    [0.10216116905212, 32.05783081054690, -2.34721755981445, -0.50361156463623],
    [-1.91097259521484, 1.71382904052734, -0.00400543212891, -0.05741119384766],
]
_HE4_A_RIGHT = [
    [0.05338427424431, 0, 0, 0],
    [0.05952465534210, 0, 0, 0],
    [-0.06360262632370, 0.10678052902222, -0.09491866827011, 0.00710757449269],
    [0, 0.01665188372135, 0.01846204698086, -0.00118747074157],
    [-0.73502779006958, 0.01925575733185, -0.00459562242031, 0.00212036073208],
    [0, -0.02121581137180, -0.02116791903973, 0.01581159234047],
    [0.83494758605957, 0.02122657001019, -0.03787973523140, 0.00035400385968],
    [0, 0.01398963481188, -0.00090675335377, -0.29051351547241],
]
_HE4_B = [
    [0, 0, 0, 0],
    [0, 0, 0, 0],
    [0.12433505058289, 0.08278584480286, -2.75247764587402, -0.01788876950741],
    [-0.03635892271996, 0.47509527206421, 0.01429074257612, 0],
    [0.30449151992798, 0.01495801657438, -0.49651837348938, -0.20674192905426],
    [0.28773546218872, -0.54450607299805, -0.01637935638428, 0],
    [-0.01907348632812, 0.01636743545532, -0.54453611373901, 0.23484230041504],
    [-4.82063293457031, -0.00038146972656, 0, 0],
]
_HE4_C = [
    [0, 0, 0, 0, 0, 0.0595, 0.05329, -0.9968],
    [1, 0, 0, 0, 0, 0, 0, 0],
    [0, 1, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, -0.05348, 1, 0, 0, 0],
    [0, 0, 1, 0, 0, 0, 0, 0],
    [0, 0, 0, 1, 0, 0, 0, 0],
]

_TG1_A = [
    [0, 1, 0, 0, 0, 0, 0, 0, 0, 0],
    [0, -0.11323, -0.98109, -11.847, -11.847, -63.08, -34.339, -34.339, -27.645, 0],
    [324.121, -1.1755, -29.101, 0.12722, 2.83448, -967.73, -678.14, -678.14, 0, -129.29],
    [-127.3, 0.46167, 11.4294, -1.0379, 13.1237, 380.079, 266.341, 266.341, 0, 1054.85],
    [-186.05, 0.67475, 16.7045, 0.86092, -17.068, 555.502, 389.268, 389.268, 0, -874.92],
    [341.917, 1.09173, 1052.75, 756.465, 756.465, -29.774, 0.16507, 3.27626, 0, 0],
    [-30.748, -0.09817, -94.674, -68.029, -68.029, 2.67753, -2.6558, 4.88497, 0, 0],
    [-302.36, -0.96543, -930.96, -668.95, -668.95, 26.3292, 2.42028, -9.5603, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0, -1.6667, 0],
    [0, 0, 0, 0, 0, 0, 0, 0, 0, -10],
]

_AGS_A = [
    [0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    [-0.202, -1.15, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, -2.36, -13.6, -12.8, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, -1.62, -9.4, -9.15, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0],
    [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1],
    [0, 0, 0, 0, 0, 0, 0, 0, -188, -111.6, -116.4, -20.8],
]
_AGS_B = [
    [0, 0],
    [1.0439, 4.1486],
    [0, 0],
    [0, 0],
    [-1.794, 2.6775],
    [0, 0],
    [0, 0],
    [1.0439, 4.1486],
    [0, 0],
    [0, 0],
    [0, 0],
    [-1.794, 2.6775],
]

_BDT1_A = [
    [-0.014, 0.0043, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    [0.0095, -0.0138, 0.0046, 0, 0, 0, 0, 0, 0, 0, 0.0005],
    [0, 0.0095, -0.0141, 0.0063, 0, 0, 0, 0, 0, 0, 0.0002],
    [0, 0, 0.0095, -0.0158, 0.011, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, 0.0095, -0.0312, 0.015, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0.0202, -0.0352, 0.022, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0.0202, -0.0422, 0.028, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0.0202, -0.0482, 0.037, 0, 0.0002],
    [0, 0, 0, 0, 0, 0, 0, 0.0202, -0.0572, 0.042, 0.0005],
    [0, 0, 0, 0, 0, 0, 0, 0, 0.0202, -0.0483, 0.0005],
    [0.0255, 0, 0, 0, 0, 0, 0, 0, 0, 0.0255, -0.0185],
]
_BDT1_B = [
    [0, 0, 0],
    [0.000005, -0.00004, 0.0025],
    [0.000002, -0.00002, 0.005],
    [0.000001, -0.00001, 0.005],
    [0, 0, 0.005],
    [0, 0, 0.005],
    [-0.000005, 0.00001, 0.005],
    [-0.00001, 0.00003, 0.005],
    [-0.00004, 0.000005, 0.0025],
    [-0.00002, 0.000002, 0.0025],
    [0.00046, 0.00046, 0],
]

_DIS1_A11 = [
    [0.144, -0.058, 0.056, 0.042],
    [-0.506, -0.236, -0.020, -0.012],
    [0, 0, -0.278, 0.291],
    [0, 0, 0, -0.330],
]
_DIS1_A12 = [
    [0.120, 2.1454, 0, 0.080],
    [-0.06, -0.909, 1.093, -0.040],
    [0, 0, 0, 0.580],
    [0, 0, 0, 0],
]
_DIS1_A21 = [
    [0, 0, 0.303, 0.029],
    [-0.154, 0.133, -0.006, -0.004],
    [-0.345, 0.304, -0.018, -0.014],
    [0, 0, 0, 0.247],
]
_DIS1_A22 = [
    [-1.67, 0, 0, 0.092],
    [-0.014, -1.688, 0.236, 0.013],
    [-0.032, -0.611, -1.824, -0.024],
    [0, 0, 0, -1.978],
]
_DIS1_B1 = [[-0.076, 0.02], [0.588, -0.006], [0, 0.152], [0, 1.45]]
_DIS1_B2 = [[0, 0.012], [0.162, -0.002], [0.414, -0.008], [0, 0.248]]


def _catalogue() -> dict[str, PublishedPlant]:
    plants = [
        _published(
            "AC1",
            "aircraft, 5 states, 3 inputs",
            f"{_COMPLEIB} AC1; from Y. S. Hung and A. G. J. MacFarlane, 'Multivariable "
            "feedback: a quasi-classical approach', Lecture Notes in Control and "
            "Information Sciences 40, Springer, 1982",
            [
                [0, 0, 1.132, 0, -1],
                [0, -0.0538, -0.1712, 0, 0.0705],
                [0, 0, 0, 1, 0],
                [0, 0.0485, 0, -0.8556, -1.013],
                [0, -0.2909, 0, 1.0532, -0.6859],
            ],
            [[0, 0, 0], [-0.12, 1, 0], [0, 0, 0], [4.419, 0, -1.665], [1.575, 0, -0.0732]],
            [[1, 0, 0, 0, 0], [0, 1, 0, 0, 0], [0, 0, 1, 0, 0]],
            T_u=0.01,
            stroke=0.1,
            duration=4.0,
            order=7,
            stable_zeros=0,
            unstable_zeros=0,
            relative_degree=2,
        ),
        _published(
            "HE2",
            "AH-64 helicopter at 130 knots",
            f"{_COMPLEIB} HE2; from Ph. M. Fitzsimons, 'Reducing the computation required "
            "to solve a standard minimax problem', Automatica 31, pp. 1885-1887, 1995",
            [
                [-0.0649, 0.0787, 0.1705, -0.5616],
                [0.0386, -0.939, 4.2277, 0.0198],
                [0.1121, -0.4254, -0.7968, 0],
                [0, 0, 1, 0],
            ],
            [[-0.9454, 0.5313], [-8.6476, -10.769], [19.0824, -2.8959], [0, 0]],
            [[1, 0, 0, 0], [0, 0, 0, 1]],
            T_u=0.01,
            stroke=0.1,
            duration=4.0,
            order=7,
            stable_zeros=0,
            unstable_zeros=1,
            relative_degree=2,
        ),
        _published(
            "REA2",
            "chemical reactor",
            f"{_COMPLEIB} REA2 (REA1 without the last row of C); from Y. S. Hung and "
            "A. G. J. MacFarlane, 'Multivariable feedback: a quasi-classical approach', "
            "Lecture Notes in Control and Information Sciences 40, Springer, 1982",
            [
                [1.4, -0.208, 6.715, -5.676],
                [-0.581, -4.29, 0, 0.675],
                [1.067, 4.273, -6.654, 5.893],
                [0.048, 4.273, 1.343, -2.104],
            ],
            [[0, 0], [5.679, 0], [1.136, -3.146], [1.136, 0]],
            [[1, 0, 1, -1], [0, 1, 0, 0]],
            T_u=0.01,
            stroke=1.0,
            duration=2.0,
            order=7,
            stable_zeros=2,
            unstable_zeros=0,
            relative_degree=1,
        ),
        _published(
            "DIS1",
            "decentralized interconnected system, two 4-state subsystems",
            f"{_COMPLEIB} DIS1; from H. Singh, R. H. Brown and D. S. Naidu, 'Unified "
            "approach to linear quadratic regulator with time-scale property', Optimal "
            "Control Applications and Methods 22, pp. 1-16, 2001",
            np.block(
                [
                    [np.array(_DIS1_A11), np.array(_DIS1_A12)],
                    [np.array(_DIS1_A21), np.array(_DIS1_A22)],
                ]
            ),
            scipy.linalg.block_diag(np.array(_DIS1_B1), np.array(_DIS1_B2)),
            np.eye(8)[:4],
            T_u=0.01,
            stroke=1.0,
            duration=4.0,
            order=7,
            stable_zeros=2,
            unstable_zeros=0,
            relative_degree=1,
        ),
        _published(
            "DIS2",
            "decentralized system with two control stations",
            f"{_COMPLEIB} DIS2; from W. Q. Liu and V. Sreeram, 'New algorithm for "
            "computing LQ suboptimal output feedback gains of decentralized control "
            "systems', J. Optimization Theory and Applications 93, 1997",
            [[-4, 2, 1], [3, -2, 5], [-7, 0, 3]],
            [[1, 0], [1, 0], [0, 1]],
            [[0, 1, 0], [0, 0, 1]],
            T_u=0.01,
            stroke=1.0,
            duration=2.0,
            order=7,
            stable_zeros=1,
            unstable_zeros=0,
            relative_degree=1,
        ),
        _published(
            "DIS3",
            "large-scale interconnected system",
            f"{_COMPLEIB} DIS3; from M. Saif and Y. Guan, 'Decentralized state "
            "estimation in large-scale interconnected dynamical systems', Automatica 28, "
            "pp. 215-219, 1992",
            [
                [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                [-1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
                [1.0, -2.0, -1.0, -1.0, 1.0, 1.0],
                [0.0, 0.0, 0.0, -1.0, 0.0, 0.0],
                [-8.0, 1.0, -1.0, -1.0, -2.0, 0.0],
                [4.0, -0.5, 0.5, 0.0, 0.0, -4.0],
            ],
            [[0, 1, 0, 0], [1, 0, 0, 0], [1, 1, 0, 0], [0, 0, 0, -1], [0, 0, 1, 0], [0, 0, 0, 1]],
            [[0, 1, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 0, 0, 1, 0], [0, 0, 0, 0, 0, 1]],
            T_u=0.01,
            stroke=1.0,
            duration=2.0,
            order=7,
            stable_zeros=1,
            unstable_zeros=1,
            relative_degree=1,
        ),
        _published(
            "TG1",
            "turbo-generator",
            f"{_COMPLEIB} TG1; from Y. S. Hung and A. G. J. MacFarlane, 'Multivariable "
            "feedback: a quasi-classical approach', Lecture Notes in Control and "
            "Information Sciences 40, Springer, 1982, pp. 117 and 167",
            _TG1_A,
            [[0, 0]] * 8 + [[1.6667, 0], [0, 10]],
            [[1, 0, 0, 0, 0, 0, 0, 0, 0, 0], [-0.49134, 0, -0.63203, 0, 0, -0.20743, 0, 0, 0, 0]],
            T_u=0.01,
            stroke=0.01,
            duration=2.0,
            order=7,
            stable_zeros=5,
            unstable_zeros=0,
            relative_degree=3,
        ),
        _published(
            "AGS",
            "automobile gas turbine",
            f"{_COMPLEIB} AGS; from Y. S. Hung and A. G. J. MacFarlane, 'Multivariable "
            "feedback: a quasi-classical approach', Lecture Notes in Control and "
            "Information Sciences 40, Springer, 1982, pp. 27 and 163",
            _AGS_A,
            _AGS_B,
            [
                [0.264, 0.806, -1.42, -15, 0, 0, 0, 0, 0, 0, 0, 0],
                [0, 0, 0, 0, 0, 4.9, 2.12, 1.95, 9.35, 25.8, 7.14, 0],
            ],
            T_u=0.3,
            stroke=1.0,
            duration=8.0,
            order=7,
            stable_zeros=9,
            unstable_zeros=0,
            relative_degree=1,
        ),
        _published(
            "BDT1",
            "binary distillation tower with pressure variation",
            f"{_COMPLEIB} BDT1; from E. J. Davison (ed.), 'Benchmark problems for control "
            "system design', Report of the IFAC Theory Committee, 1990",
            _BDT1_A,
            _BDT1_B,
            [
                [0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0],
                [1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
                [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1],
            ],
            T_u=10.0,
            stroke=0.01,
            duration=1024.0,
            order=7,
            stable_zeros=7,
            unstable_zeros=0,
            relative_degree=2,
        ),
        _published(
            "NN8",
            "3-state, 2-input example",
            f"{_COMPLEIB} NN8 (no further source given in COMPleib.m)",
            [[-0.2, 0.1, 1], [-0.05, 0, 0], [0, 0, -1]],
            [[0, 1], [0, 0.7], [1, 0]],
            [[1, 0, 0], [0, 1, 0]],
            T_u=0.01,
            stroke=1.0,
            duration=4.0,
            order=7,
            stable_zeros=0,
            unstable_zeros=0,
            relative_degree=1,
        ),
        _published(
            "NN12",
            "output feedback pole placement example",
            f"{_COMPLEIB} NN12; from J. Rosenthal and X. A. Wang, 'Output feedback pole "
            "placement with dynamic compensators', IEEE Trans. Automatic Control 41(6), "
            "pp. 830-843, 1996, Example 3.14",
            [
                [0, 0, 0, 0, 0, 0],
                [1, 0, 0, 0, 0, -1],
                [0, 1, 0, 0, 0, 0],
                [0, 0, 0, 0, 0, 0],
                [0, 0, 0, 1, 0, 0],
                [0, 0, -1, 0, 1, 0],
            ],
            (-np.array([[1, 3], [0, 0], [0, -1], [0, 1], [0, 1], [0, 0]], dtype=float)),
            [[0, 0, 1, 0, 0, 0], [0, 0, 0, 0, 0, 1]],
            T_u=0.01,
            stroke=1.0,
            duration=4.0,
            order=7,
            stable_zeros=1,
            unstable_zeros=0,
            relative_degree=2,
        ),
        _published(
            "NN13",
            "H-infinity toolbox test plant (SLICOT)",
            f"{_COMPLEIB} NN13; from D.-W. Gu, P. Hr. Petkov and M. M. Konstantinov, "
            "'H_inf and H_2 optimization toolbox in SLICOT', SLICOT Working Note 1999-12, "
            "p. 15",
            [
                [-1, 0, 4, 5, -3, -2],
                [-2, 4, -7, -2, 0, 3],
                [-6, 9, -5, 0, 2, -1],
                [-8, 4, 7, -1, -3, 0],
                [2, 5, 8, -9, 1, -4],
                [3, -5, 8, 0, 2, -6],
            ],
            [[1, 0], [-5, 2], [7, -2], [1, -2], [0, 5], [-6, -2]],
            [[9, -3, 4, 0, 3, 7], [0, 1, -2, 1, -6, -2]],
            T_u=0.001,
            stroke=1.0,
            duration=1.0,
            order=7,
            stable_zeros=3,
            unstable_zeros=1,
            relative_degree=1,
        ),
        _published(
            "HE4",
            "helicopter (Westland Lynx, linearized at hover)",
            f"{_COMPLEIB} HE4; from S. Skogestad and I. Postlethwaite, 'Multivariable "
            "feedback control: analysis and design', Wiley, 1996, Section 12.2, p. 472 "
            "(data unscaled, from the book's file Sec12_2.m)",
            np.hstack([np.array(_HE4_A_LEFT), np.array(_HE4_A_RIGHT)]),
            _HE4_B,
            _HE4_C,
            output_rows=(0, 1, 2, 3),
            outputs_note="the four controlled outputs of Skogestad & Postlethwaite Sec. "
            "12.2 (heave velocity, pitch attitude, roll attitude, heading rate): rows 1-4 "
            "of the published C, the same rows COMPleib takes as C1 in HE5; rows 5-6 "
            "(body-axis roll and pitch rates) are extra measurements for feedback",
            T_u=0.01,
            stroke=0.1,
            duration=4.0,
            order=7,
            stable_zeros=2,
            unstable_zeros=0,
            relative_degree=2,
        ),
        _published(
            "ROC9-plant",
            "two-mass-spring system (Wie-Bernstein benchmark), k = 1",
            f"{_COMPLEIB} ROC9, the plant (A, B, C) before COMPleib appends nc = 2 "
            "controller states; from M. Chilali and P. Gahinet, 'H_inf design with pole "
            "placement constraints: an LMI approach', IEEE Trans. Automatic Control 41(3), "
            "pp. 358-367, 1996",
            *_mass_spring_chain(2),
            T_u=0.05,
            stroke=1.0,
            duration=8.0,
            order=9,
            stable_zeros=0,
            unstable_zeros=0,
            relative_degree=4,
        ),
        _published(
            "ROC8-plant",
            "three-mass-spring system, k = 1",
            f"{_COMPLEIB} ROC8, the plant (A, B, C) before COMPleib appends nc = 3 "
            "controller states; from L. El Ghaoui, F. Oustry and M. AitRami, 'A cone "
            "complementarity linearization algorithm for static output feedback and "
            "related problems', IEEE Trans. Automatic Control 42(8), pp. 1171-1176, 1997",
            *_mass_spring_chain(3),
            T_u=0.05,
            stroke=1.0,
            duration=16.0,
            order=13,
            stable_zeros=0,
            unstable_zeros=0,
            relative_degree=6,
        ),
        _published(
            "ROC1-plant",
            "four-disk control system, controllable companion form",
            f"{_COMPLEIB} ROC1, the plant (A, B, C) before COMPleib appends nc = 1 "
            "controller state; from K. Zhou, J. C. Doyle and K. Glover, 'Robust and "
            "optimal control', Prentice Hall, 1996, p. 517",
            [
                [-0.161, -6.004, -0.58215, -9.9835, -0.40727, -3.982, 0, 0],
                [1, 0, 0, 0, 0, 0, 0, 0],
                [0, 1, 0, 0, 0, 0, 0, 0],
                [0, 0, 1, 0, 0, 0, 0, 0],
                [0, 0, 0, 1, 0, 0, 0, 0],
                [0, 0, 0, 0, 1, 0, 0, 0],
                [0, 0, 0, 0, 0, 1, 0, 0],
                [0, 0, 0, 0, 0, 0, 1, 0],
            ],
            [[1], [0], [0], [0], [0], [0], [0], [0]],
            [[0, 0, 6.4432e-3, 2.3196e-3, 7.1252e-2, 1.0002, 0.10455, 0.99551]],
            T_u=0.1,
            stroke=1.0,
            duration=16.0,
            order=7,
            stable_zeros=3,
            unstable_zeros=2,
            relative_degree=3,
        ),
        _published(
            "ROC4-plant",
            "four-disk control system, observable companion form",
            f"{_COMPLEIB} ROC4, the plant (A, B, C) before COMPleib appends nc = 1 "
            "controller state; from D. S. Bernstein and W. M. Haddad, 'LQG control with "
            "an H_inf performance bound: a Riccati equation approach', IEEE Trans. "
            "Automatic Control 34(3), pp. 293-305, 1989",
            [
                [-0.1610, 1, 0, 0, 0, 0, 0, 0],
                [-6.0040, 0, 1, 0, 0, 0, 0, 0],
                [-0.5822, 0, 0, 1, 0, 0, 0, 0],
                [-9.9835, 0, 0, 0, 1, 0, 0, 0],
                [-0.4073, 0, 0, 0, 0, 1, 0, 0],
                [-3.9820, 0, 0, 0, 0, 0, 1, 0],
                [0, 0, 0, 0, 0, 0, 0, 1],
                [0, 0, 0, 0, 0, 0, 0, 0],
            ],
            [[0], [0], [0.0064], [0.00235], [0.0713], [1.002], [0.1045], [0.995]],
            [[1, 0, 0, 0, 0, 0, 0, 0]],
            T_u=0.1,
            stroke=1.0,
            duration=16.0,
            order=7,
            stable_zeros=3,
            unstable_zeros=2,
            relative_degree=3,
        ),
        _published(
            "HDD",
            "hard-disk-drive head positioning, full-order seek model (rigid body + 6 modes)",
            "IEEJ HDD benchmark problem ('Magnetic-head positioning control system in "
            "HDDs', HDD benchmark working group / MSS benchmark working group of the IEEJ, "
            "Ver. 1.0a 2007): hdd_plantparam_v1.m (m, Tp, Kf, MechFn0, MechZeta0, "
            "MechGain0), make_plant.m and SetPlantModel.m (Pf = (1/Tp) PfMech Kg, seek "
            "mode); output in tracks, input VCM current in A; the 10 us input delay Td "
            "is left out (mrff has no delays)",
            *_hdd_benchmark(),
            T_u=60 / 7200 / 220 / 2,
            stroke=100.0,
            duration=2.0**-9,
            order=7,
            stable_zeros=8,
            unstable_zeros=4,
            relative_degree=2,
        ),
    ]
    return {plant.name: plant for plant in plants}


#: Every published plant, by name.
PUBLISHED_PLANTS: dict[str, PublishedPlant] = _catalogue()


def published_plant(name: str) -> PublishedPlant:
    """The published plant called ``name`` (a key of :data:`PUBLISHED_PLANTS`).

    Raises
    ------
    ParameterError
        For an unknown name; the message lists the known ones.
    """
    if name not in PUBLISHED_PLANTS:
        raise ParameterError(f"name must be one of {sorted(PUBLISHED_PLANTS)}, got {name!r}")
    return PUBLISHED_PLANTS[name]
