"""State trajectory: mrff against a literal sympy implementation of eq. (19), and the
evaluation time of ``x_d(t)`` at many instants.

The sympy side follows the paper step by step on the stage, with the float model data
turned into exact rationals: the SVD of ``B`` (eq. 7, exact, sympy), the change of
coordinates and the split of eqs. (10)-(13), the stacked matrix of eq. (16), its symbolic
inverse (eq. 17), ``x(s) = U [CU; W_l(s)]^-1 [y(s); 0]`` (eq. 18) and the inverse Laplace
transform (eq. 19) of that times the Laplace transform of the reference's first polynomial
piece (valid from the start of the move up to its first break point). It runs once: it
takes seconds, mrff milliseconds.
"""

from __future__ import annotations

import time

import control
import numpy as np

import mrff
from benchmarks._common import Config, Section, best_of, best_of_cold, count, seconds, stage_case
from mrff.plant import plant_matrices


def _sympy_eq19(plant, reference, instants: np.ndarray) -> tuple[float, np.ndarray]:
    """``x_d(instants)`` from a literal eq. (19) in sympy; returns (seconds, states)."""
    import sympy as sp  # only the benchmark needs sympy

    begin = time.perf_counter()
    A, B, C, _ = plant_matrices(plant)
    n, m = B.shape

    def exact(matrix):
        return sp.Matrix(*matrix.shape, [sp.Rational(float(v)) for v in matrix.ravel()])

    A_s, B_s, C_s = exact(A), exact(B), exact(C)
    s, t = sp.symbols("s t", positive=True)
    # eq. (7): B = U Sigma V*, completed to a square orthogonal U by the null space of U^T
    U_thin, _, _ = B_s.singular_value_decomposition()
    U = U_thin.row_join(sp.Matrix.hstack(*[v / v.norm() for v in U_thin.T.nullspace()]))
    # eqs. (10)-(16): W(s) = sI - U^-1 A U (U^-1 = U^T), lower n - m rows, stacked with C U
    W = s * sp.eye(n) - U.T * A_s * U
    stacked = (C_s * U).col_join(W[m:, :])
    # eqs. (17), (18): x(s) = U [CU; W_l(s)]^-1 [y(s); 0]
    transfer = (U * sp.simplify(stacked.inv(method="LU"))[:, :m]).applyfunc(sp.simplify)
    # y(s) of the first polynomial piece (local variable = t - start), exact coefficients
    coefficients = np.asarray(reference.coefficients)[:, 0, :]  # (degree + 1, p), highest first
    degree = coefficients.shape[0] - 1
    y_s = [
        sum(
            sp.Rational(float(coefficients[degree - k, j])) * sp.factorial(k) / s ** (k + 1)
            for k in range(degree + 1)
        )
        for j in range(m)
    ]
    # eq. (19): inverse Laplace transform, entry by entry
    x_t = []
    for i in range(n):
        expression = sp.expand(sum(transfer[i, j] * y_s[j] for j in range(m)))
        x_t.append(sp.inverse_laplace_transform(expression, s, t))
    functions = [sp.lambdify(t, expression.subs(sp.Heaviside(t), 1), "numpy") for expression in x_t]
    local = instants - reference.start
    states = np.column_stack([np.broadcast_to(f(local), local.shape) for f in functions])
    return time.perf_counter() - begin, states.astype(float)


def run(config: Config) -> Section:
    section = Section("State trajectory")
    plant, reference, _ = stage_case()
    first_break = float(reference.breakpoints[1])
    instants = np.linspace(reference.start, first_break, 1001)[:-1]
    sympy_seconds, sympy_states = _sympy_eq19(plant, reference, instants)
    repeats = config.pick(config.repeats, 2)
    build, trajectory = best_of_cold(lambda r: mrff.state_trajectory(plant, r), repeats, reference)
    evaluate, states = best_of(lambda: trajectory(instants), repeats)
    scale = np.abs(sympy_states).max(axis=0)
    deviation = (np.abs(states - sympy_states).max(axis=0) / scale).max()
    section.text(
        "The 2-DOF stage in physical coordinates, the paper's 100 um / 100 urad move in 20 ms. "
        "sympy: a literal eq. (19) (exact SVD of B, symbolic inverse of [CU; W_l(s)], inverse "
        "Laplace transform of its product with y_d(s) on the first polynomial piece), run "
        f"once. Both evaluated at {instants.size} instants in [0, {first_break * 1e3:g} ms)."
    )
    section.table(
        ["method", "time", "largest deviation from sympy (relative to max abs x_i)"],
        [
            ["sympy eq. (19), symbolic + inverse Laplace", seconds(sympy_seconds), "(reference)"],
            [
                "mrff.state_trajectory (build + evaluate)",
                seconds(build + evaluate),
                f"{deviation:.1e}",
            ],
            ["speed-up", f"{sympy_seconds / (build + evaluate):,.0f}x", ""],
        ],
    )
    # evaluation time at many instants (the former bench_state_trajectory.py)
    many = config.pick(1_000_000, 2_000)
    t = np.linspace(-0.01, 0.04, many)
    cases = {
        "stage, physical": mrff.state_trajectory(plant, reference),
        "stage, balanced": mrff.state_trajectory(mrff.balanced_realization(plant).plant, reference),
    }
    zeros_plant = control.ss(control.tf([1.0, 100.0, -30000.0], np.poly([-50, -80, -120, -200])))
    siso = mrff.point_to_point(1e-4, 0.02)
    cases["SISO, one stable + one unstable zero"] = mrff.state_trajectory(zeros_plant, siso)
    rows = []
    for name, xd in cases.items():
        grid = np.linspace(xd.start - 0.005, 0.04, many) if "zero" in name else t
        value, _ = best_of(lambda xd=xd, grid=grid: xd(grid), repeats)
        slope, _ = best_of(lambda xd=xd, grid=grid: xd(grid, derivative=1), repeats)
        rows.append([name, seconds(value), seconds(slope), f"{many / value:,.3g}"])
    section.text(f"Evaluation of x_d(t) and x_d'(t) at {count(many)} instants:")
    section.table(["case", "x_d", "x_d'", "instants/s (x_d)"], rows)
    return section
