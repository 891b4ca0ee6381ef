"""PID feedback per axis and the exact closed-loop sampled-data simulation.

The paper's experiment (Fig. 7) runs every method with "PID controllers tuned to have 20 Hz
closed loop pole" on each axis. This module gives that controller a stated design rule
(:func:`design_pid`) and simulates feedforward plus feedback on a continuous plant, exact
between samples (:func:`closed_loop`).

Design rule (pole placement on G_2)
-----------------------------------
For the axis model ``G_2(s) = 1 / (M s^2 + D s + K)`` and the PID with a first-order
derivative filter ``C(s) = K_p + K_i / s + K_d s / (tau s + 1)``, the closed-loop
characteristic polynomial ``(M s^2 + D s + K) s (tau s + 1) + K_p s (tau s + 1) +
K_i (tau s + 1) + K_d s^2`` is of degree four. Its ``s^4`` and ``s^3`` coefficients,
``M tau`` and ``M + D tau``, do not depend on the gains, so the rule is::

    M tau s^4 + (M + D tau) s^3 + ... = M tau (s + w_c)^3 (s + p),
    tau = 1 / (r w_c),     p = 1 / tau + D / M - 3 w_c,

three closed-loop poles exactly at ``-w_c = -2 pi f_c`` (``f_c`` = 20 Hz in the paper) and
the fourth, fast one at ``-p`` (about ``(r - 3) w_c``). The remaining three coefficients are
linear in the gains and give, with ``(s + w_c)^3 (s + p) = s^4 + c_3 s^3 + c_2 s^2 + c_1 s
+ c_0``::

    K_i = M tau c_0,   K_p = M tau c_1 - K - K_i tau,   K_d = M tau c_2 - D - K tau - K_p tau.

Without the filter (``tau -> 0``) this is the textbook ``M s^3 + (D + K_d) s^2 + (K + K_p) s +
K_i = M (s + w_c)^3``. The continuous controller, in state space (an integrator and a
low-pass state per axis), is discretized by Tustin (bilinear) at ``T_u``.

Sampled-data loop
-----------------
At every ``T_u`` (``T_y = T_u``) the controller reads the measured output ``y[k] + v[k]``
(``v`` seeded sensor noise) and the feedback reference ``r[k]``, and the plant receives the
held ``u[k] = u_ff[k] + u_fb[k]``. The plant's ZOH matrices and the controller are merged into
one discrete closed-loop system that is propagated once (:func:`mrff.numerics.recursion.propagate`),
so the result is exact between samples and there is no Python loop over samples.

Computation delay: by default none. ``u_fb[k]`` uses ``y[k]`` (the paper's Fig. 2 has no
delay block, and the pole-placement rule assumes none). ``computation_delay=1`` applies
``u_fb[k]`` one sample later, as a controller that computes during the period would.

Feedback reference: the nominal output
--------------------------------------
By default the feedback compares the measurement with the *nominal output*: the output that
the method's own design model produces when driven by its feedforward. For the proposed
method it is G_4 under ``u_ff``. At frame instants this equals ``y_d`` (perfect tracking on
the model), and between frames it is the motion the design intends. The feedback therefore
acts on model error, disturbances and noise only. On a perfect model it adds nothing, so
perfect tracking survives closing the loop, and it never fights the intended intersample
motion. This is the two-degree-of-freedom structure of perfect tracking control (Fujimoto et
al., 2001). The alternative, ``"desired"``, is the sampled ``y_d(k T_y)``. It makes the
feedback also correct a method's own modelling shortcuts, the way the paper's conventional
method 1 relies on feedback to suppress the coupling.

The code lives in two internal modules: :mod:`~mrff.feedback.pid` (the design rule) and
:mod:`~mrff.feedback.closed_loop` (the sampled-data loop). This package is the public
surface.
"""

from mrff.feedback.closed_loop import (
    FEEDBACK_REFERENCES,
    MAX_INTERSAMPLE_POINTS,
    ClosedLoopResult,
    closed_loop,
    closed_loop_matrices,
    nominal_output,
)

# mrff.experiment's sweeps reuse one prepared loop for several signals
from mrff.feedback.closed_loop import _prepare_loop as _prepare_loop
from mrff.feedback.closed_loop import _run_loop as _run_loop
from mrff.feedback.pid import PIDController, design_pid, pid_gains, second_order_coefficients
from mrff.feedback.pid import PIDGains as PIDGains

__all__ = [
    "FEEDBACK_REFERENCES",
    "MAX_INTERSAMPLE_POINTS",
    "ClosedLoopResult",
    "PIDController",
    "closed_loop",
    "closed_loop_matrices",
    "design_pid",
    "nominal_output",
    "pid_gains",
    "second_order_coefficients",
]
