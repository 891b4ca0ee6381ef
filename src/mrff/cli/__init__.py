"""The ``mrff`` command.

Each subcommand lives in its own module of this package (``model``, ``design``,
``reproduce``), which provides ``configure(parser)`` to add its
options and ``run(arguments) -> int``. Errors that mrff raises on bad input (``MRFFError``,
``MRFFTypeError``), a file system error (any ``OSError``) or a bad option become one line on
stderr and exit code 2; anything unexpected becomes one line and exit code 1 (see
:func:`main`). No error prints a traceback unless ``MRFF_TRACEBACK=1``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import warnings
from collections.abc import Sequence

from threadpoolctl import threadpool_limits

from mrff._version import __version__
from mrff.errors import MRFFError, MRFFTypeError

__all__ = ["main"]

# name -> (module, one-line help). Modules are imported only when their command runs, so
# that ``mrff --help`` stays fast and a broken leaf cannot break the others.
COMMANDS: dict[str, tuple[str, str]] = {
    "model": ("mrff.cli.model", "print the paper's 2-DOF stage model (Table I, eqs. 50-52)"),
    "design": ("mrff.cli.design", "design a verified multirate feedforward for a plant file"),
    "reproduce": ("mrff.cli.reproduce", "the paper's case study: results, figures, report"),
}


class _OneLineParser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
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


class _SafeStream:
    """A stdout/stderr proxy that cannot raise out of a ``print``.

    Text that the stream's encoding cannot hold (a non-ASCII path with
    ``PYTHONIOENCODING=ascii``) is written with backslash escapes. When the reader of a
    pipe goes away (``mrff ... | head -1``) the stream falls silent: its descriptor is
    pointed at ``os.devnull``, as the Python documentation recommends for SIGPIPE, so the
    command still finishes (and writes its files) and the interpreter's last flush does
    not fail.
    """

    def __init__(self, stream) -> None:
        self._stream = stream
        self.silenced = False

    def write(self, text: str) -> int:
        if self.silenced:
            return len(text)
        try:
            return self._stream.write(text)
        except UnicodeEncodeError:
            encoding = getattr(self._stream, "encoding", None) or "ascii"
            escaped = text.encode(encoding, "backslashreplace").decode(encoding)
            return self._write_quietly(escaped)
        except BrokenPipeError:
            self._silence()
            return len(text)

    def _write_quietly(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._silence()
            return len(text)

    def flush(self) -> None:
        if self.silenced:
            return
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._silence()

    def _silence(self) -> None:
        self.silenced = True
        try:
            descriptor = self._stream.fileno()
        except (OSError, ValueError, AttributeError):
            return
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, descriptor)
        finally:
            os.close(devnull)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _os_error_message(error: OSError) -> str:
    """One line for an ``OSError``: what went wrong and with which file."""
    filename = error.filename
    name = os.fsdecode(filename) if isinstance(filename, (str, bytes)) else filename
    if isinstance(error, FileNotFoundError) and name is not None:
        message = f"file not found: {name}"
    elif isinstance(error, IsADirectoryError) and name is not None:
        message = f"{name} is a folder, not a file"
    else:
        what = error.strerror or str(error) or type(error).__name__
        message = f"{what}: {name}" if name is not None else what
        if error.filename2 is not None:
            message += f" -> {os.fsdecode(error.filename2)}"
    return message


def _notes(error: BaseException) -> str:
    notes = getattr(error, "__notes__", None) or ()
    return "".join(f"; {_one_line(note)}" for note in notes)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``mrff`` command; returns the exit code.

    0 success; 2 bad input, a bad file or a file system error (``OSError``: missing or
    unreadable file, disk full, read-only folder), each one line on stderr; 1 a failed
    computation or an unexpected error (one line; ``MRFF_TRACEBACK=1`` re-raises it for the
    traceback); 130 interrupted (SIGINT or SIGTERM: outputs are cleaned up first). A
    closed stdout is not an error: the output is dropped and the command finishes.
    """
    streams = sys.stdout, sys.stderr
    if sys.stdout is not None:
        sys.stdout = _SafeStream(sys.stdout)
    if sys.stderr is not None:
        sys.stderr = _SafeStream(sys.stderr)
    try:
        return _run(argv)
    except KeyboardInterrupt:  # before the command started (while importing)
        print("mrff: interrupted", file=sys.stderr)
        return 130
    finally:
        if sys.stdout is not None:
            sys.stdout.flush()
        sys.stdout, sys.stderr = streams


def _run(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    arguments = parser.parse_args(argv)
    module = importlib.import_module(arguments._module)
    command = arguments.command

    def one_line_warning(message, category, filename, lineno, file=None, line=None):
        print(
            f"mrff {command}: warning: {_one_line(message)} ({category.__name__})", file=sys.stderr
        )

    def terminate(signum, frame):  # SIGTERM unwinds like Ctrl-C: outputs are cleaned up
        raise KeyboardInterrupt

    def error_line(text: str) -> None:
        print(f"mrff {command}: error: {text}", file=sys.stderr)

    previous_handler = signal.signal(signal.SIGTERM, terminate)
    previous_warning = warnings.showwarning
    warnings.showwarning = one_line_warning
    try:
        # mrff's matrices are small (n <= a few hundred): a multi-threaded BLAS only adds
        # synchronization, which on a loaded machine makes a 6x6 expm ~100x slower.
        with threadpool_limits(limits=1, user_api="blas"):
            return int(module.run(arguments) or 0)
    except (MRFFError, MRFFTypeError) as error:
        error_line(_one_line(error) + _notes(error))
        return 2
    except OSError as error:
        error_line(_os_error_message(error) + _notes(error))
        return 2
    except KeyboardInterrupt:
        print(f"mrff {command}: interrupted", file=sys.stderr)
        return 130
    except MemoryError as error:
        if os.environ.get("MRFF_TRACEBACK"):
            raise
        detail = f": {_one_line(error)}" if str(error) else ""
        error_line(f"out of memory{detail}; try a shorter duration or a longer T_u")
        return 1
    except Exception as error:
        if os.environ.get("MRFF_TRACEBACK"):
            raise
        print(
            f"mrff: internal error: {type(error).__name__}: {_one_line(error)}"
            " (set MRFF_TRACEBACK=1 for the traceback; please report it)",
            file=sys.stderr,
        )
        return 1
    finally:
        warnings.showwarning = previous_warning
        signal.signal(signal.SIGTERM, previous_handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
