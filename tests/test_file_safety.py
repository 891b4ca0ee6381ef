"""File safety as a property: a write never loses or changes a file it did not create.

The write protocol (:mod:`mrff.files.atomic`, and the results folder of ``reproduce`` in
:mod:`mrff.reproduce.output_folder`) is run once to count its file system calls; then, for every
call ``k`` and every kind of fault -- an ``OSError`` (EIO, disk full), a
``KeyboardInterrupt`` raised by the call, and SIGINT / SIGTERM arriving at that call --
it is run again with the fault at call ``k``. After each run the folder must hold exactly
the previous files with their previous bytes, or exactly the complete new set, and
nothing else (no hidden temporary or backup file).
"""

from __future__ import annotations

import errno
import json
import os
import signal
import tempfile
from pathlib import Path

import pytest

import mrff.files.atomic as atomic
import mrff.reproduce as reproduce_module
from _write_faults import StepFaults, snapshot
from mrff.errors import ParameterError
from mrff.files.atomic import write_all
from mrff.reproduce import Section, SectionOutput, reproduce

FAULTS = {
    "EIO": lambda: OSError(errno.EIO, "Input/output error"),  # any OSError takes this path
    "KeyboardInterrupt": KeyboardInterrupt,
    "SIGINT": lambda: "SIGINT",
    "SIGTERM": lambda: "SIGTERM",
}
#: SIGINT and SIGTERM take the same path (deferred, then raised again): one is enough for
#: the variants of the protocol
FEWER_FAULTS = ("EIO", "KeyboardInterrupt", "SIGTERM")

NEW = {"u.csv": b"new csv\n", "u.npz": b"new npz" * 1000, "u.h": b"/* new */\n"}
#: which of the targets exist before the write, with their old bytes
SCENARIOS = {
    "none exist": {},
    "all exist": {"u.csv": b"old csv\n", "u.npz": b"old npz", "u.h": b"/* old */\n"},
    "some exist": {"u.csv": b"old csv\n", "u.h": b"/* old */\n", "notes.txt": b"user's"},
}


@pytest.fixture(autouse=True)
def sigterm_unwinds():
    """SIGTERM raises KeyboardInterrupt, as the ``mrff`` command arranges."""

    def terminate(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminate)
    yield
    signal.signal(signal.SIGTERM, previous)


def _prepare(folder: Path, files: dict) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        (folder / name).write_bytes(data)


def _write(folder: Path) -> None:
    write_all([folder / name for name in NEW], list(NEW.values()))


def _count(scenario: str, no_links: bool = False) -> int:
    """The file system calls of a successful write in ``scenario``."""
    with tempfile.TemporaryDirectory() as root:
        folder = Path(root)
        _prepare(folder, SCENARIOS[scenario])
        monkeypatch = pytest.MonkeyPatch()
        try:
            if no_links:
                _without_hard_links(monkeypatch)
            faults = StepFaults(monkeypatch, [atomic])
            _write(folder)
        finally:
            monkeypatch.undo()
        return len(faults.log)


def _without_hard_links(monkeypatch) -> None:
    def no_link(*args, **kwargs):
        raise OSError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(atomic.os, "link", no_link)


def _check_outcome(folder: Path, before: dict, raised: BaseException | None, where: str):
    after = snapshot(folder)
    complete = {**before, **NEW}
    assert after in (before, complete), f"{where}: {sorted(after)} (raised {raised!r})"
    if raised is None:
        assert after == complete, where  # a write that returns has written everything
    elif isinstance(raised, OSError) and after != before:
        pytest.fail(f"{where}: an OSError was raised but the new files are in place")


def _fault_cases(no_links: bool = False):
    for scenario in SCENARIOS:
        for call in range(1, _count(scenario, no_links) + 1):
            for fault in FEWER_FAULTS if no_links else FAULTS:
                yield pytest.param(scenario, call, fault, id=f"{scenario}-{call}-{fault}")


@pytest.mark.parametrize(("scenario", "call", "fault"), list(_fault_cases()))
def test_write_all_fault_at_each_step(tmp_path, monkeypatch, scenario, call, fault):
    _prepare(tmp_path, SCENARIOS[scenario])
    before = snapshot(tmp_path)
    faults = StepFaults(monkeypatch, [atomic], call, FAULTS[fault]())
    raised = None
    try:
        _write(tmp_path)
    except (OSError, KeyboardInterrupt) as error:
        raised = error
    monkeypatch.undo()
    assert len(faults.log) >= call
    _check_outcome(tmp_path, before, raised, f"{scenario}, {fault} at call {call}")


# a file system without hard links: existing targets are renamed to their backups instead
@pytest.mark.parametrize(
    ("scenario", "call", "fault"),
    [case for case in _fault_cases(no_links=True) if case.values[0] != "none exist"],
)
def test_write_all_without_hard_links_fault_at_each_step(
    tmp_path, monkeypatch, scenario, call, fault
):
    _prepare(tmp_path, SCENARIOS[scenario])
    before = snapshot(tmp_path)
    _without_hard_links(monkeypatch)
    StepFaults(
        monkeypatch,
        [atomic],
        call,
        FAULTS[fault](),
        calls=("open", "write", "fsync", "fchmod", "replace", "unlink"),
    )
    raised = None
    try:
        _write(tmp_path)
    except (OSError, KeyboardInterrupt) as error:
        raised = error
    monkeypatch.undo()
    _check_outcome(tmp_path, before, raised, f"{scenario}, {fault} at call {call}")


@pytest.mark.parametrize("code", [errno.EROFS, errno.EACCES, errno.ENOSPC, errno.EDQUOT])
def test_read_only_or_full_folder_changes_nothing(tmp_path, monkeypatch, code):
    # chmod cannot stop root from writing: the refusal is injected where it would come
    _prepare(tmp_path, SCENARIOS["some exist"])
    before = snapshot(tmp_path)
    call = "write" if code in (errno.ENOSPC, errno.EDQUOT) else "open"
    StepFaults(monkeypatch, [atomic], 1, OSError(code, os.strerror(code)), calls=(call,))
    with pytest.raises(OSError) as raised:
        _write(tmp_path)
    monkeypatch.undo()
    assert raised.value.errno == code
    assert snapshot(tmp_path) == before


def test_a_failed_restore_keeps_the_old_file_and_says_where(tmp_path, monkeypatch):
    _prepare(tmp_path, {"u.csv": b"old csv\n"})
    real_replace = os.replace
    calls = []

    def replace(source, target):
        calls.append(target)
        if len(calls) == 2:  # the new npz cannot be placed, and then ...
            raise OSError(errno.EIO, "Input/output error")
        if len(calls) == 3:  # ... the csv's backup cannot be renamed back
            raise OSError(errno.EIO, "Input/output error")
        real_replace(source, target)

    monkeypatch.setattr(atomic.os, "replace", replace)
    with pytest.raises(OSError) as raised:
        _write(tmp_path)
    monkeypatch.undo()
    (note,) = raised.value.__notes__
    backup = Path(note.rsplit(" it is kept as ", 1)[1])
    assert backup.read_bytes() == b"old csv\n"  # the user's bytes are not lost
    assert "could not restore" in note and str(tmp_path / "u.csv") in note


def test_success_keeps_mode_and_leaves_only_the_targets(tmp_path):
    _prepare(tmp_path, SCENARIOS["all exist"])
    os.chmod(tmp_path / "u.csv", 0o640)
    _write(tmp_path)
    assert snapshot(tmp_path) == NEW
    assert (tmp_path / "u.csv").stat().st_mode & 0o777 == 0o640


def test_a_symlink_target_is_replaced_not_its_destination(tmp_path):
    precious = tmp_path / "precious.txt"
    precious.write_bytes(b"keep")
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "u.csv").symlink_to(precious)
    _write(folder)
    assert precious.read_bytes() == b"keep"
    assert (folder / "u.csv").read_bytes() == NEW["u.csv"]


def test_signals_are_delivered_after_the_write(tmp_path, monkeypatch):
    # SIGINT during the last rename: the write completes, then KeyboardInterrupt is raised
    received = []
    previous = signal.signal(signal.SIGUSR1, lambda *args: received.append(1))
    try:
        count = _count("none exist")
        StepFaults(monkeypatch, [atomic], count, "SIGUSR1")  # not deferred: handled at once
        _write(tmp_path)
    finally:
        signal.signal(signal.SIGUSR1, previous)
    monkeypatch.undo()
    assert received == [1] and snapshot(tmp_path) == NEW
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# ---- the results folder of reproduce -------------------------------------------------------
def _section(names: dict):
    def write(context):
        for name, text in names.items():
            (context.directory / name).write_text(text)
        context.files += list(names)
        return SectionOutput("## tiny\n", {"tiny": sorted(names)})

    return Section("tiny", write)


NEW_OUTPUTS = {"a.txt": "new a", "b.txt": "new b"}
PREVIOUS_RUN = {
    "results.json": json.dumps(
        {"generator": "mrff reproduce", "files": ["a.txt", "stale.txt", "results.json"]}
    ).encode(),
    "a.txt": b"old a",
    "stale.txt": b"an output of the earlier run only",
}
FOLDERS = {
    "new folder": None,
    "earlier run": PREVIOUS_RUN,
    "merge beside foreign": {**PREVIOUS_RUN, "thesis.tex": b"precious", "c.txt": b"user's"},
}


@pytest.fixture
def no_study(monkeypatch):
    monkeypatch.setattr(reproduce_module, "case_study", lambda *args, **kwargs: None)


def _reproduce(root: Path, folder: str) -> None:
    reproduce(
        root / "parent" / "out",
        sections=[_section(NEW_OUTPUTS)],
        merge=folder == "merge beside foreign",
    )


def _prepare_folder(root: Path, folder: str) -> None:
    if FOLDERS[folder] is not None:
        _prepare(root / "parent" / "out", FOLDERS[folder])


REPRODUCE_MODULES = [atomic, reproduce_module]
REPRODUCE_CALLS = ("link", "replace", "rename", "unlink", "rmdir", "mkdir", "open", "fsync")


def _reproduce_count(folder: str) -> tuple[int, dict]:
    with tempfile.TemporaryDirectory() as root:
        monkeypatch = pytest.MonkeyPatch()
        try:
            monkeypatch.setattr(reproduce_module, "case_study", lambda *a, **k: None)
            _prepare_folder(Path(root), folder)
            faults = StepFaults(monkeypatch, REPRODUCE_MODULES, calls=REPRODUCE_CALLS)
            _reproduce(Path(root), folder)
        finally:
            monkeypatch.undo()
        return len(faults.log), snapshot(root)


_REPRODUCE_RUNS = {folder: _reproduce_count(folder) for folder in FOLDERS}


def test_reproduce_replaces_its_own_files_and_keeps_foreign_ones():
    for folder in FOLDERS:
        complete = _REPRODUCE_RUNS[folder][1]
        out = {
            name.split("/", 2)[2]: data for name, data in complete.items() if name.count("/") == 2
        }
        assert out["a.txt"] == b"new a" and out["b.txt"] == b"new b"
        assert "stale.txt" not in out  # the earlier run's output that this run does not write
        assert json.loads(out["results.json"])["files"] == [
            "a.txt",
            "b.txt",
            "report.md",
            "results.json",
        ]
        if folder == "merge beside foreign":
            assert out["thesis.tex"] == b"precious" and out["c.txt"] == b"user's"
        assert not [name for name in complete if Path(name).name.startswith(".")]


@pytest.mark.parametrize(
    ("folder", "call", "fault"),
    [
        pytest.param(folder, call, fault, id=f"{folder}-{call}-{fault}")
        for folder in FOLDERS
        for call in range(1, _REPRODUCE_RUNS[folder][0] + 1)
        for fault in FEWER_FAULTS
    ],
)
def test_reproduce_fault_at_each_step(tmp_path, monkeypatch, no_study, folder, call, fault):
    _prepare_folder(tmp_path, folder)
    before = snapshot(tmp_path)
    StepFaults(monkeypatch, REPRODUCE_MODULES, call, FAULTS[fault](), calls=REPRODUCE_CALLS)
    raised = None
    try:
        _reproduce(tmp_path, folder)
    except (OSError, KeyboardInterrupt, ParameterError) as error:
        raised = error
    monkeypatch.undo()
    after = snapshot(tmp_path)
    complete = _REPRODUCE_RUNS[folder][1]
    where = f"{folder}, {fault} at call {call} (raised {raised!r})"
    assert after in (before, complete), f"{where}: {sorted(after)}"
    if raised is None:
        assert after == complete, where


def test_reproduce_refuses_foreign_files_and_names_them(tmp_path, no_study):
    out = tmp_path / "out"
    _prepare(out, {**PREVIOUS_RUN, **{f"mine{i}.dat": b"x" for i in range(10)}})
    before = snapshot(tmp_path)
    with pytest.raises(
        ParameterError,
        match=r"holds 10 file\(s\) not written by mrff reproduce: "
        r"'mine0.dat', 'mine1.dat'.* and 2 more.*--merge",
    ):
        reproduce(out, sections=[_section(NEW_OUTPUTS)])
    assert snapshot(tmp_path) == before


def test_reproduce_refuses_files_added_while_it_ran(tmp_path, no_study):
    out = tmp_path / "out"
    _prepare(out, PREVIOUS_RUN)

    def user_adds_a_file(context):
        (out / "added.txt").write_text("written by the user meanwhile")
        return SectionOutput("", {})

    with pytest.raises(ParameterError, match=r"'added\.txt'"):
        reproduce(out, sections=[Section("meanwhile", user_adds_a_file)])
    assert snapshot(tmp_path) == {
        **{f"out/{k}": v for k, v in PREVIOUS_RUN.items()},
        "out": None,
        "out/added.txt": b"written by the user meanwhile",
    }


def test_merge_refuses_a_foreign_file_named_like_an_output(tmp_path, no_study):
    out = tmp_path / "out"
    _prepare(out, {**PREVIOUS_RUN, "b.txt": b"the user's b"})
    before = snapshot(tmp_path)
    with pytest.raises(ParameterError, match=r"with the names of its outputs: 'b\.txt'"):
        reproduce(out, sections=[_section(NEW_OUTPUTS)], merge=True)
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("listed", ["../escape.txt", ".hidden", "/etc/passwd", "sub/x", 5])
def test_only_plain_names_of_an_earlier_run_count_as_its_own(tmp_path, no_study, listed):
    out = tmp_path / "out"
    _prepare(
        out,
        {
            "results.json": json.dumps(
                {"generator": "mrff reproduce", "files": [listed, "results.json"]}
            ).encode()
        },
    )
    (tmp_path / "escape.txt").write_bytes(b"outside")
    before = snapshot(tmp_path)
    reproduce(out, sections=[_section(NEW_OUTPUTS)])
    after = snapshot(tmp_path)
    assert after["escape.txt"] == b"outside"
    assert {k: v for k, v in after.items() if not k.startswith("out")} == {
        k: v for k, v in before.items() if not k.startswith("out")
    }


@pytest.mark.parametrize("where", ["root", "cwd", "parent of cwd"])
def test_reproduce_refuses_the_root_and_the_working_directory(tmp_path, monkeypatch, where):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    out = {"root": "/", "cwd": ".", "parent of cwd": ".."}[where]
    message = {
        "root": "root of the file system",
        "cwd": "is the current directory",
        "parent of cwd": "a parent of the current directory",
    }[where]
    with pytest.raises(ParameterError, match=message):
        reproduce(out, sections=[])
    assert snapshot(tmp_path) == {"work": None}
