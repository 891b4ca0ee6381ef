"""The ``mrff`` command.

Each subcommand lives in its own module, which provides ``configure(parser)`` to add its
options and ``run(arguments) -> int``. Errors that mrff raises on bad input (``MRFFError``,
``MRFFTypeError``), a missing file or a bad option become one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import warnings
from collections.abc import Sequence

from threadpoolctl import threadpool_limits

from mrff.errors import MRFFError, MRFFTypeError

__all__ = ["main"]

# name -> (module, one-line help). Modules are imported only when their command runs, so
# that ``mrff --help`` stays fast and a broken leaf cannot break the others.
COMMANDS: dict[str, tuple[str, str]] = {
    "model": ("mrff._cli_model", "print the paper's 2-DOF stage model (Table I, eqs. 50-52)"),
    "design": ("mrff._cli_design", "design a verified multirate feedforward for a plant file"),
    "reproduce": ("mrff._cli_reproduce", "the paper's case study: results, figures, report"),
}


class _OneLineParser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    from mrff import __version__

    parser = _OneLineParser(
        prog="mrff",
        description="Multirate feedforward perfect tracking control for MIMO motion systems.",
    )
    parser.add_argument("--version", action="version", version=f"mrff {__version__}")
    subparsers = parser.add_subparsers(
        dest="command", metavar="COMMAND", parser_class=_OneLineParser
    )
    subparsers.required = True
    for name, (module_name, help_text) in COMMANDS.items():
        subparser = subparsers.add_parser(name, help=help_text, description=help_text)
        subparser.set_defaults(_module=module_name)
        importlib.import_module(module_name).configure(subparser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``mrff`` command; returns the exit code (0 success, 2 bad input)."""
    parser = build_parser()
    arguments = parser.parse_args(argv)
    module = importlib.import_module(arguments._module)
    command = arguments.command

    def one_line_warning(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        print(f"mrff {command}: warning: {text} ({category.__name__})", file=sys.stderr)

    def terminate(signum, frame):  # SIGTERM unwinds like Ctrl-C: outputs are cleaned up
        raise KeyboardInterrupt

    previous_handler = signal.signal(signal.SIGTERM, terminate)
    previous_warning = warnings.showwarning
    warnings.showwarning = one_line_warning
    try:
        # mrff's matrices are small (n <= a few hundred): a multi-threaded BLAS only adds
        # synchronization, which on a loaded machine makes a 6x6 expm ~100x slower.
        with threadpool_limits(limits=1, user_api="blas"):
            return int(module.run(arguments) or 0)
    except (MRFFError, MRFFTypeError) as error:
        message = " ".join(str(error).split())
        print(f"mrff {arguments.command}: error: {message}", file=sys.stderr)
        return 2
    except FileNotFoundError as error:
        print(f"mrff {arguments.command}: error: file not found: {error.filename}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"mrff {arguments.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = previous_warning
        signal.signal(signal.SIGTERM, previous_handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
