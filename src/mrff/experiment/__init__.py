"""Feedback on a perturbed plant: the analog of the paper's experiment (Fig. 7), and a sweep.

What the modules hold (see :mod:`mrff.experiment.run` for the method; the public names
are all here): ``run`` one
experiment (:func:`run_experiment`), ``perturbation`` the true plant, ``designs`` the three
designs, ``sweep`` the Monte-Carlo sweep (:func:`monte_carlo`).
:func:`write_experiment` (files, figures and Markdown) lives on the report's side and is
loaded on first use (see ``__getattr__`` below).
"""

from mrff.experiment.designs import METHODS, ExperimentConditions
from mrff.experiment.perturbation import (
    DEFAULT_EXPERIMENT_PERTURBATION,
    Perturbation,
    add_output_resonance,
)
from mrff.experiment.run import ExperimentResult, run_experiment
from mrff.experiment.sweep import (
    MAX_SWEEP_SAMPLES,
    SWEPT_PARAMETERS,
    SweepResult,
    _Progress,  # noqa: F401 (the progress bar, used by the tests)
    available_cpus,
    monte_carlo,
    worker_processes,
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

#: Names kept here for their documented path whose code lives elsewhere, loaded on first use
#: (PEP 562): the writer draws figures and writes the report's Markdown, so it belongs to the
#: report (:mod:`mrff.reproduce.report.experiment`), which depends on this package, not the
#: other way round. Importing it here at import time would close an import circle.
_ON_THE_REPORT_SIDE = {"write_experiment": "mrff.reproduce.report.experiment"}


def __getattr__(name: str):
    """``mrff.experiment.write_experiment``: imported from the report side on first use."""
    if name in _ON_THE_REPORT_SIDE:
        import importlib

        value = getattr(importlib.import_module(_ON_THE_REPORT_SIDE[name]), name)
        globals()[name] = value  # later look-ups are plain attribute reads
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
