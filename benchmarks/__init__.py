"""mrff benchmarks: speed, scale and accuracy against the alternatives, side by side.

Run everything with ``python -m benchmarks`` (or ``python3 dev.py bench``); it writes
``benchmarks/RESULTS.md``. ``--quick`` runs tiny sizes (the smoke test uses it). One module
per measured topic:

- :mod:`benchmarks.state_trajectory`: mrff against a literal sympy eq. (19);
- :mod:`benchmarks.feedforward`: feedforward generation throughput, 10^3..10^7 frames;
- :mod:`benchmarks.simulation`: ``mrff.simulate`` against ``scipy.signal.dlsim`` and
  ``control.forced_response``, with agreement against the plain sequential recursion;
- :mod:`benchmarks.design`: design time for random stable plants, n = 4..200, m = 1..8;
- :mod:`benchmarks.accuracy`: frame-instant error against T_u and the lifted B's condition.

The measurements run with one BLAS thread (threadpoolctl) unless ``--blas-threads`` says
otherwise; see RESULTS.md for why.
"""
