"""Drift: ``mrff.numerics.recursion.propagate`` against a long-double plain loop on undamped plants.

Undamped plants (a double integrator, an undamped 50 Hz mode, a 2x2 undamped coupled
plant) keep every rounding error: nothing decays. The reference is the plain recursion
``x[k+1] = Phi x[k] + Gamma u[k]`` with the same double ``Phi``, ``Gamma`` evaluated in
``np.longdouble`` (64-bit significand on x86: 11 bits more than double). Both the plain
double loop and mrff's block recursion are measured against it; the target (issue 10,
item 7) is mrff's error no worse than 3x the plain double loop's over 10^7 samples.

Run alone: ``python -m benchmarks.drift [samples]`` (default 10^7: a few minutes, the
two loops are Python loops).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from benchmarks._common import Config, Section, Target, count, seconds
from mrff.numerics.recursion import propagate
from mrff.plant import zoh_matrices

T_U = 200e-6
TARGET_SAMPLES = 10**7
TARGET_RATIO = 3.0


def undamped_plants():
    """``(name, A, B)`` of the three undamped plants, SI units (m, m/s; input in N/kg)."""
    yield "double integrator", np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    omega = 2 * np.pi * 50.0
    yield (
        "undamped 50 Hz mode",
        np.array([[0.0, 1.0], [-(omega**2), 0.0]]),
        np.array([[0.0], [1.0]]),
    )
    stiffness = np.array([[2.0, -1.0], [-1.0, 2.0]]) * (2 * np.pi * 30.0) ** 2
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-stiffness, np.zeros((2, 2))]])
    yield "2x2 undamped coupled", A, np.vstack([np.zeros((2, 2)), np.eye(2)])


def plain_loop(Phi, Gamma, u, x0, dtype) -> np.ndarray:
    """The recursion, one sample at a time, in ``dtype``."""
    P, G, inputs = Phi.astype(dtype), Gamma.astype(dtype), u.astype(dtype)
    states = np.empty((u.shape[0] + 1, Phi.shape[0]), dtype=dtype)
    states[0] = x0
    for k in range(u.shape[0]):
        states[k + 1] = P @ states[k] + G @ inputs[k]
    return states


def drift(A, B, K: int, seed: int = 1) -> tuple[float, float, float]:
    """``(plain error, mrff error, mrff seconds)``: max over states of
    ``max_k |x - x_longdouble| / max_k |x_longdouble|``, random input and initial state."""
    Phi, Gamma = zoh_matrices(A, B, T_U)
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((K, B.shape[1]))
    x0 = rng.standard_normal(A.shape[0])
    exact = plain_loop(Phi, Gamma, u, x0, np.longdouble)
    scale = np.abs(exact).max(axis=0).astype(float)

    def error(states):
        return float((np.abs(states - exact).astype(float) / scale).max())

    plain = error(plain_loop(Phi, Gamma, u, x0, np.float64))
    begin = time.perf_counter()
    fast = propagate(Phi, Gamma, u, x0)
    elapsed = time.perf_counter() - begin
    return plain, error(fast), elapsed


def run(config: Config, samples: int | None = None) -> Section:
    section = Section("Drift on undamped plants")
    K = samples if samples is not None else config.pick(TARGET_SAMPLES, 2000)
    extended = np.finfo(np.longdouble).eps < np.finfo(np.float64).eps
    if not extended:
        section.text("np.longdouble is plain double on this platform: no reference, not run.")
        return section
    rows, worst = [], 0.0
    for name, A, B in undamped_plants():
        plain, fast, elapsed = drift(A, B, K)
        ratio = fast / plain
        worst = max(worst, ratio)
        rows.append(
            [name, count(K), f"{plain:.1e}", f"{fast:.1e}", f"{ratio:.2f}", seconds(elapsed)]
        )
    section.text(
        f"T_u = {T_U * 1e6:g} us, seeded random input and initial state. Error = max over "
        "states of max |x - x_longdouble| / max |x_longdouble|, against the plain loop in "
        "np.longdouble with the same double Phi, Gamma."
    )
    section.table(
        ["plant", "samples", "plain double loop", "mrff propagate", "ratio", "propagate time"],
        rows,
    )
    if K >= TARGET_SAMPLES:
        section.targets.append(
            Target(
                "propagate error vs the plain double loop, undamped plants, 10^7 samples",
                f"{worst:.2f}x (worst plant)",
                f"<= {TARGET_RATIO:g}x",
                worst <= TARGET_RATIO,
            )
        )
    return section


if __name__ == "__main__":
    from threadpoolctl import threadpool_limits

    horizon = int(float(sys.argv[1])) if len(sys.argv) > 1 else TARGET_SAMPLES
    with threadpool_limits(limits=1, user_api="blas"):
        result = run(Config(), samples=horizon)
    print("\n".join(result.lines))
    for target in result.targets:
        print(f"{target.name}: {target.measured} ({target.limit}, passed: {target.passed})")
