"""Feedback on a perturbed plant: the analog of the paper's experiment (Fig. 7), and a sweep.

The public names are those of :mod:`mrff.experiment.run` (see its docstring). Internal
modules: :mod:`~mrff.experiment.perturbation` (the true plant), :mod:`~mrff.experiment.designs`
(the three designs), :mod:`~mrff.experiment.sweep` (the Monte-Carlo sweep).
"""

from mrff.experiment.run import (
    DEFAULT_EXPERIMENT_PERTURBATION,
    MAX_SWEEP_SAMPLES,
    METHODS,
    SWEPT_PARAMETERS,
    ExperimentConditions,
    ExperimentResult,
    Perturbation,
    SweepResult,
    _Progress,  # noqa: F401 (the progress bar, used by the tests)
    add_output_resonance,
    available_cpus,
    monte_carlo,
    run_experiment,
    worker_processes,
    write_experiment,
)

__all__ = [
    "DEFAULT_EXPERIMENT_PERTURBATION",
    "MAX_SWEEP_SAMPLES",
    "METHODS",
    "SWEPT_PARAMETERS",
    "ExperimentConditions",
    "ExperimentResult",
    "Perturbation",
    "SweepResult",
    "add_output_resonance",
    "available_cpus",
    "monte_carlo",
    "run_experiment",
    "worker_processes",
    "write_experiment",
]
