"""``mrff reproduce``: the paper's case study, written to a folder (results, figures, report).

Beyond the paper: ``--experiment`` (PID feedback on a perturbed plant, the analog of Fig. 7,
and a Monte-Carlo sweep: ``--samples``, ``--seed``, ``--jobs``) and ``--six-dof``. The
section on a stage with unstable zeros is always in the report.
"""

from __future__ import annotations

import argparse
import sys
import time

from mrff.errors import ParameterError

#: Defaults shown in --help; the study's own defaults are the same (CaseStudyOptions).
_DEFAULT_T_U = 200e-6
_DEFAULT_INDICES = "2,2"
_DEFAULT_SAMPLES = 100


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="output folder (default: ./mrff-results); an existing one is written into only "
        "if it holds nothing but an earlier run's results (see --merge)",
    )
    parser.add_argument(
        "--merge",
        action="store_true",
        help="write into an existing --out folder that also holds other files; they are left "
        "untouched (one named like an output is refused)",
    )
    parser.add_argument(
        "--T-u",
        dest="T_u",
        metavar="SECONDS",
        default=None,
        help=f"input hold period T_u in s (default {_DEFAULT_T_U:g})",
    )
    parser.add_argument(
        "--indices",
        metavar="S1,S2",
        default=None,
        help=f"controllability indices of the proposed method (default {_DEFAULT_INDICES})",
    )
    parser.add_argument(
        "--g2",
        choices=("decoupled", "dominant"),
        default="decoupled",
        help="second-order nominal model G_2 of the conventional methods (default decoupled)",
    )

    beyond = parser.add_argument_group("beyond the paper")
    beyond.add_argument(
        "--experiment",
        action="store_true",
        help="add PID feedback on a perturbed plant (analog of Fig. 7) and a Monte-Carlo "
        "sweep over parameter errors",
    )
    beyond.add_argument(
        "--samples",
        metavar="K",
        type=int,
        default=None,
        help=f"plants in the Monte-Carlo sweep (default {_DEFAULT_SAMPLES}; needs --experiment)",
    )
    beyond.add_argument(
        "--seed",
        metavar="S",
        type=int,
        default=None,
        help="seed of the sweep (default 0; needs --experiment)",
    )
    beyond.add_argument(
        "--jobs",
        metavar="N",
        type=int,
        default=None,
        help="worker processes for the sweep (default 1; the numbers do not depend on it; "
        "needs --experiment)",
    )
    beyond.add_argument(
        "--six-dof",
        dest="six_dof",
        action="store_true",
        help="add perfect tracking on all six outputs of the 6-DOF stage",
    )


def _experiment_options(arguments: argparse.Namespace):
    given = [
        f"--{name}" for name in ("samples", "seed", "jobs") if getattr(arguments, name) is not None
    ]
    if not arguments.experiment:
        if given:
            raise ParameterError(f"{', '.join(given)} only apply to the sweep: add --experiment")
        return None
    from mrff.reproduce import ExperimentOptions

    values = {
        name: getattr(arguments, name)
        for name in ("samples", "seed", "jobs")
        if getattr(arguments, name) is not None
    }
    try:
        return ExperimentOptions(**values)
    except ParameterError as error:
        raise ParameterError(f"--{error}") from error


def _parse_T_u(text: str | None) -> float:
    if text is None:
        return _DEFAULT_T_U
    try:
        return float(text)
    except ValueError as error:
        raise ParameterError(
            f"--T-u must be a number of seconds such as 200e-6, got {text!r}"
        ) from error


def _parse_indices(text: str | None) -> tuple[int, ...]:
    text = _DEFAULT_INDICES if text is None else text
    try:
        return tuple(int(part) for part in text.split(","))
    except ValueError as error:
        raise ParameterError(
            f"--indices must be comma-separated integers such as 2,2, got {text!r}"
        ) from error


def run(arguments: argparse.Namespace) -> int:
    start = time.perf_counter()

    def progress(message: str) -> None:
        print(f"[{time.perf_counter() - start:5.1f} s] {message}", file=sys.stderr, flush=True)

    T_u = _parse_T_u(arguments.T_u)
    indices = _parse_indices(arguments.indices)
    experiment = _experiment_options(arguments)
    progress("setting up the case study")
    from mrff.reproduce import CaseStudyOptions, reproduce

    options = CaseStudyOptions(T_u=T_u, indices=indices, g2=arguments.g2)
    command = "mrff reproduce" + "".join(
        f" {flag} {value}"
        for flag, value in (
            ("--T-u", arguments.T_u),
            ("--indices", arguments.indices),
            ("--g2", None if arguments.g2 == "decoupled" else arguments.g2),
            ("--samples", arguments.samples),
            ("--seed", arguments.seed),
            ("--jobs", arguments.jobs),
        )
        if value is not None
    )
    command += "".join(
        flag
        for flag, on in (
            (" --experiment", arguments.experiment),
            (" --six-dof", arguments.six_dof),
            (" --merge", arguments.merge),
        )
        if on
    )
    result = reproduce(
        arguments.out,
        options,
        experiment=experiment,
        six_dof=arguments.six_dof,
        progress=progress,
        command=command,
        merge=arguments.merge,
    )
    print(f"wrote {len(result.files)} files to {result.directory}")
    print(f"open {result.directory / 'report.md'}")
    return 0
