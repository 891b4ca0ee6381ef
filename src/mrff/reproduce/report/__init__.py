"""The reproduction report: which sections, in which order.

Each section is a :class:`~mrff.reproduce.report.base.Section` that turns the case study (and any
study of its own) into Markdown, figures and entries of ``results.json``:

1. to 4. the paper's case study (:mod:`mrff.reproduce.report.paper`), always;
then, beyond the paper,

- the feedback experiment, the analog of Fig. 7 with a Monte-Carlo sweep
  (:mod:`mrff.reproduce.report.experiment`, ``--experiment``; ``results.json`` keys
  ``experiment`` and ``monte_carlo``);
- the 6-DOF stage (:mod:`mrff.reproduce.report.six_dof`, ``--six-dof``; key ``six_dof``);
- a stage with unstable zeros and preactuation (:mod:`mrff.reproduce.report.unstable_zeros`,
  always; key ``unstable_zeros``);
- the stage on a snap-limited set-point from motion limits
  (:mod:`mrff.reproduce.report.motion_profile`, always; key ``motion_profile``).
"""

from __future__ import annotations

from mrff.reproduce.report.base import ROUND_OFF, Section, SectionContext, SectionOutput
from mrff.reproduce.report.experiment import ExperimentOptions, experiment_section
from mrff.reproduce.report.motion_profile import MOTION_PROFILE_SECTION
from mrff.reproduce.report.paper import PAPER_SECTIONS
from mrff.reproduce.report.six_dof import SIX_DOF_SECTION
from mrff.reproduce.report.unstable_zeros import UNSTABLE_ZEROS_SECTION

__all__ = [
    "MOTION_PROFILE_SECTION",
    "PAPER_SECTIONS",
    "ROUND_OFF",
    "SECTIONS",
    "SIX_DOF_SECTION",
    "UNSTABLE_ZEROS_SECTION",
    "ExperimentOptions",
    "Section",
    "SectionContext",
    "SectionOutput",
    "experiment_section",
    "report_sections",
]


def report_sections(
    *, experiment: ExperimentOptions | None = None, six_dof: bool = False
) -> tuple[Section, ...]:
    """The report's sections in order.

    Parameters
    ----------
    experiment : ExperimentOptions, optional
        Add the feedback experiment and its sweep with these options.
    six_dof : bool
        Add the 6-DOF stage.

    Returns
    -------
    tuple of Section
        The paper's four sections, the optional ones, then the unstable-zeros and the
        motion-profile sections.
    """
    sections = list(PAPER_SECTIONS)
    if experiment is not None:
        sections.append(experiment_section(experiment))
    if six_dof:
        sections.append(SIX_DOF_SECTION)
    sections.append(UNSTABLE_ZEROS_SECTION)
    sections.append(MOTION_PROFILE_SECTION)
    return tuple(sections)


#: The default report (``mrff reproduce`` without options).
SECTIONS: tuple[Section, ...] = report_sections()
