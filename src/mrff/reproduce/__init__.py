"""The paper's case study (Section III) and beyond, written to a folder.

Two steps, kept apart so that the numbers can be used without writing anything:

- :func:`case_study` designs the proposed method (in the balanced realization, as the paper
  does) and the conventional methods 1 and 2 (on the second-order models G_2), simulates
  each one exactly on the physical plant with feedback 0, and returns a typed
  :class:`CaseStudy`: errors, inputs, every admissible index choice, and a breakdown of why
  the conventional methods miss perfect tracking (model mismatch, coupling, discretization
  of the precompensator).
- :func:`reproduce` writes ``results.json``, the figures (PNG and SVG) and ``report.md``
  into a folder, all or nothing: it builds a hidden temporary folder and moves its files
  into place only when everything succeeded, never touching files it did not write. The
  report is a list of :class:`Section` objects (:func:`report_sections`); a new part of
  the study is one more section.

Beyond the paper (each a section with its own key in ``results.json``): the feedback
experiment with a Monte-Carlo sweep (``experiment=ExperimentOptions(...)``, keys
``experiment`` and ``monte_carlo``), the 6-DOF stage (``six_dof=True``, key ``six_dof``) and
a stage with unstable zeros (always, key ``unstable_zeros``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from mrff._version import __version__
from mrff.reproduce.case_study import (
    METHODS,
    CaseStudy,
    CaseStudyOptions,
    IndexChoiceRun,
    MethodRun,
    Progress,
    _quiet,
    case_study,
)
from mrff.reproduce.error_sources import ErrorBreakdown
from mrff.reproduce.output_folder import GENERATOR, check_target, jsonable, staging
from mrff.reproduce.report import (
    SECTIONS,
    ExperimentOptions,
    Section,
    SectionContext,
    SectionOutput,
    report_sections,
)
from mrff.reproduce.report.base import UNITS

__all__ = [
    "DEFAULT_OUT",
    "METHODS",
    "SECTIONS",
    "CaseStudy",
    "CaseStudyOptions",
    "ErrorBreakdown",
    "ExperimentOptions",
    "IndexChoiceRun",
    "MethodRun",
    "Reproduction",
    "Section",
    "SectionContext",
    "SectionOutput",
    "case_study",
    "report_sections",
    "reproduce",
]

#: Folder (relative to the working directory) that :func:`reproduce` writes by default.
DEFAULT_OUT = "mrff-results"


# ---- writing ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Reproduction:
    """What :func:`reproduce` wrote.

    Attributes
    ----------
    directory : Path
        The output folder (absolute).
    study : CaseStudy
    files : tuple of str
        Names of the files in ``directory``.
    results : dict
        The content of ``results.json``.
    """

    directory: Path
    study: CaseStudy = field(repr=False)
    files: tuple[str, ...]
    results: dict = field(repr=False)


def reproduce(
    out: str | os.PathLike | None = None,
    options: CaseStudyOptions | None = None,
    *,
    experiment: ExperimentOptions | None = None,
    six_dof: bool = False,
    sections: Iterable[Section] | None = None,
    progress: Progress = _quiet,
    command: str = "mrff reproduce",
    merge: bool = False,
) -> Reproduction:
    """Run the case study and write ``results.json``, the figures and ``report.md``.

    Parameters
    ----------
    out : path, optional
        Output folder, :data:`DEFAULT_OUT` in the working directory by default. Missing
        parent folders are created. An existing folder is written into only if it is empty
        or holds nothing but an earlier run's files (those its ``results.json`` lists):
        they are replaced, and those this run does not write are removed.
    options : CaseStudyOptions, optional
        The paper's conditions by default.
    experiment : ExperimentOptions, optional
        Add the feedback experiment (analog of Fig. 7) and its Monte-Carlo sweep.
    six_dof : bool
        Add the 6-DOF stage.
    sections : iterable of Section, optional
        The report's sections; by default :func:`report_sections` with ``experiment`` and
        ``six_dof``.
    progress : callable, optional
        Called with a message before each step.
    command : str
        The command line shown in the report.
    merge : bool
        Write into an existing folder that holds other files too: they are left exactly
        as they are (one with the name of an output is refused).

    Returns
    -------
    Reproduction

    Raises
    ------
    ParameterError
        If ``out`` is the root, the working directory or one of its parents, exists and is
        a file, holds files that :func:`reproduce` did not write (listed in the message;
        unless ``merge``), or cannot be written.
    OSError
        If a file cannot be written (disk full, read-only folder): ``out`` then holds
        exactly what it held before.

    Notes
    -----
    All or nothing: everything is written into a hidden temporary folder first (a sibling
    of a new ``out``, or inside an existing one); only then are the files moved into place
    (a new ``out`` by one rename, an existing one file by file with backups kept until
    every rename succeeded, :mod:`mrff.files.atomic`). On any failure, exception or interrupt
    (SIGINT, SIGTERM) the temporary folder is removed and ``out`` holds exactly the files
    it held before; files that :func:`reproduce` did not write are never changed.
    """
    target = Path(DEFAULT_OUT if out is None else out).expanduser().absolute()
    check_target(target, merge=merge)
    if sections is None:
        sections = report_sections(experiment=experiment, six_dof=six_dof)
    sections = tuple(sections)
    study = case_study(options, progress=progress)
    with staging(target, merge=merge) as folder:
        context = SectionContext(study, folder, progress)
        results: dict = {
            "generator": GENERATOR,
            "mrff_version": __version__,
            "units": {**UNITS, "T_u": "s", "T_f": "s"},
        }
        markdown = [_header(study, command, __version__)]
        for number, section in enumerate(sections, start=1):
            context.number = number
            output = section.write(context)
            clash = set(output.results) & set(results)
            if clash:
                raise ValueError(f"section {section.name!r} overwrites results {sorted(clash)}")
            results.update(output.results)
            markdown.append(output.markdown)
        progress("writing results.json and report.md")
        results["files"] = sorted([*context.files, "results.json", "report.md"])
        (folder / "results.json").write_text(
            json.dumps(jsonable(results), indent=2, allow_nan=False) + "\n", encoding="utf-8"
        )
        (folder / "report.md").write_text("\n".join(markdown), encoding="utf-8")
    return Reproduction(target, study, tuple(results["files"]), results)


def _header(study: CaseStudy, command: str, version: str) -> str:
    return (
        "# Reproduction of the paper's case study\n\n"
        "*State Trajectory Generation of MIMO Multirate Feedforward for Perfect Tracking "
        "Control in High-Precision Stage*, Section III: the 2-DOF fine stage (translation "
        "x_m, pitch θ_y), the proposed MIMO multirate feedforward and the conventional "
        "methods 1 and 2, simulated with feedback 0.\n\n"
        "Beyond the paper, the report shows a stage with continuous-time unstable zeros "
        "(preactuation) and, when asked for, the feedback experiment (`--experiment`) and "
        "the 6-DOF stage (`--six-dof`).\n\n"
        f"Written by mrff {version} with `{command}`. All numbers are in `results.json` (SI "
        "units; one top-level key per section: `methods`, `conditions`, `error_breakdown`, "
        "`admissible_indices`, ..., `experiment` and `monte_carlo`, `six_dof`, "
        "`unstable_zeros`); every figure is also in SVG.\n"
    )
