"""Tests of mrff.files: plant/reference readers and feedforward table writers."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.io

import mrff.files.atomic as atomic
import mrff.files.tables as tables
from _write_faults import fail_replace_at
from mrff.errors import FileFormatError, MRFFTypeError, ParameterError
from mrff.files import (
    read_design_file,
    read_feedforward,
    read_plant,
    read_reference_csv,
    write_feedforward,
    write_feedforward_tables,
    write_reference_csv,
)
from mrff.models import TwoDofStage
from mrff.reference import Reference, point_to_point
from mrff.signal import FeedforwardSignal

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _toml_matrix(matrix) -> str:
    rows = ", ".join("[" + ", ".join(repr(float(x)) for x in row) + "]" for row in matrix)
    return f"[{rows}]"


def _random_plant(rng, n=4, m=2, p=2):
    return (
        rng.standard_normal((n, n)),
        rng.standard_normal((n, m)),
        rng.standard_normal((p, n)),
        rng.standard_normal((p, m)),
    )


@pytest.fixture
def signal():
    rng = np.random.default_rng(7)
    # preactuation: the first frame instant is negative; values span many magnitudes
    values = rng.standard_normal((37, 3)) * 10.0 ** rng.integers(-9, 4, size=(37, 3))
    return FeedforwardSignal.from_array(
        values,
        T_u=2e-4,
        t0=-6 * 2e-4,
        samples_per_frame=3,
        input_names=("f_x", "f_y", "tau_z"),
    )


# ---- plants ---------------------------------------------------------------------------
def test_stage_example_is_the_papers_stage_exactly():
    source = read_design_file(EXAMPLES / "stage.toml")
    expected = TwoDofStage().plant()
    for key in "ABCD":
        np.testing.assert_array_equal(getattr(source.plant, key), getattr(expected, key))
    assert source.plant.input_labels == expected.input_labels
    assert source.plant.output_labels == expected.output_labels
    assert source.plant.state_labels == expected.state_labels
    assert source.input_units == ("N", "N m")
    assert source.output_units == ("m", "rad")
    assert (source.T_u, source.indices, source.duration) == (2e-4, (2, 2), 0.04)
    reference = point_to_point([1e-4, 1e-4], 0.02, order=7)
    np.testing.assert_array_equal(source.reference.coefficients, reference.coefficients)
    assert source.reference.names == ("x_m", "theta_y")


def test_toml_round_trip_is_exact(tmp_path):
    A, B, C, D = _random_plant(np.random.default_rng(1))
    text = (
        "[plant]\n"
        f"A = {_toml_matrix(A)}\nB = {_toml_matrix(B)}\nC = {_toml_matrix(C)}\n"
        f"D = {_toml_matrix(D)}\n"
        'inputs = ["u1", "u2"]\noutputs = ["y1", "y2"]\n'
    )
    path = tmp_path / "random.toml"
    path.write_text(text)
    plant = read_plant(path)
    for key, matrix in zip("ABCD", (A, B, C, D), strict=True):
        np.testing.assert_array_equal(getattr(plant, key), matrix)
    assert plant.input_labels == ["u1", "u2"] and plant.state_labels[0] == "x[0]"
    assert plant.name == "random"
    source = read_design_file(path)
    assert source.reference is None and source.T_u is None and source.input_units is None


def test_toml_integer_entries_and_missing_d(tmp_path):
    path = tmp_path / "siso.toml"
    path.write_text("[plant]\nA = [[0, 1], [-4, -1]]\nB = [[0], [1]]\nC = [[1, 0]]\n")
    plant = read_plant(path)
    np.testing.assert_array_equal(plant.A, [[0.0, 1.0], [-4.0, -1.0]])
    np.testing.assert_array_equal(plant.D, [[0.0]])


def test_npz_round_trip_is_exact(tmp_path):
    A, B, C, D = _random_plant(np.random.default_rng(2), n=5, m=2, p=2)
    path = tmp_path / "plant.npz"
    np.savez(
        path,
        A=A,
        B=B,
        C=C,
        D=D,
        inputs=np.array(["a", "b"]),
        outputs=np.array(["y", "z"]),
        output_units=np.array(["m", "rad"]),
    )
    source = read_design_file(path)
    for key, matrix in zip("ABCD", (A, B, C, D), strict=True):
        np.testing.assert_array_equal(getattr(source.plant, key), matrix)
    assert source.plant.input_labels == ["a", "b"]
    assert source.plant.output_labels == ["y", "z"]
    assert source.output_units == ("m", "rad")


@pytest.mark.parametrize("names_as", ["cell", "char"])
def test_mat_round_trip_is_exact(tmp_path, names_as):
    A, B, C, _ = _random_plant(np.random.default_rng(3), n=4, m=2, p=2)
    if names_as == "cell":  # MATLAB {'f_x', 'tau_y'}
        inputs = np.empty((1, 2), dtype=object)
        inputs[0, 0], inputs[0, 1] = "f_x", "tau_y"
    else:  # MATLAB char(['f_x  '; 'tau_y']): a padded char matrix
        inputs = np.array(["f_x", "tau_y"])
    path = tmp_path / "plant.mat"
    scipy.io.savemat(path, {"A": A, "B": B, "C": C, "inputs": inputs})
    plant = read_plant(path)
    for key, matrix in zip("ABC", (A, B, C), strict=True):
        np.testing.assert_array_equal(getattr(plant, key), matrix)
    np.testing.assert_array_equal(plant.D, np.zeros((2, 2)))
    assert plant.input_labels == ["f_x", "tau_y"]


def _write(tmp_path, name, text):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def _assert_bad_file(reader, tmp_path, name, text, match):
    """``reader`` refuses the file ``name`` holding ``text`` with a message naming it."""
    path = _write(tmp_path, name, text)
    with pytest.raises(FileFormatError, match=match) as raised:
        reader(path)
    assert str(path) in str(raised.value)


_PLANT = "[plant]\nA = [[0, 1], [-4, -1]]\nB = [[0], [1]]\nC = [[1, 0]]\n"
BAD_PLANT_FILES = [
    ("plant.txt", "A = 1", r"unknown extension '\.txt'.*expected one of \.toml, \.npz, \.mat"),
    ("p.toml", "[plant\nA = 1", r"not valid TOML"),
    ("p.toml", b"\xff\xfe[plant]", r"not valid TOML"),
    ("p.toml", "[design]\nT_u = 1e-3\n", r"missing \[plant\] table"),
    ("p.toml", "[plant]\nA = [[0, 1], [-4, -1]]\nC = [[1, 0]]\n", r"missing B .*B \(n x m\)"),
    ("p.toml", _PLANT.replace("[-4, -1]", "[-4]"), r"A must be a rectangular matrix"),
    ("p.toml", _PLANT.replace("[-4, -1]", '[-4, "x"]'), r"A must be a matrix of numbers"),
    ("p.toml", _PLANT.replace("[-4, -1]", "[-4, nan]"), r"A contains NaN"),
    ("p.toml", _PLANT.replace("B = [[0], [1]]", "B = [[0], [1], [2]]"), r"B has shape \(3, 1\)"),
    ("p.toml", _PLANT + 'input = ["u"]\n', r"unknown key\(s\) input in \[plant\]"),
    ("p.toml", _PLANT + "[plot]\n", r"unknown key\(s\) plot in the top level"),
    ("p.toml", _PLANT + 'inputs = ["u", "v"]\n', r"inputs: 2 names given but the plant has 1 in"),
    ("p.toml", _PLANT + "inputs = [1]\n", r"inputs must be a list of strings"),
    ("p.toml", _PLANT + 'states = ["q", "q"]\n', r"states has repeated names"),
    ("p.toml", _PLANT + 'output_units = ["m", "m"]\n', r"output_units has 2 entries for 1"),
    ("p.toml", _PLANT + "[reference]\nstroke = [1, 2]\nduration = 1\n", r"stroke has 2 values"),
    ("p.toml", _PLANT + "[reference]\nstroke = 1\n", r"\[reference\] is missing duration"),
    ("p.toml", _PLANT + "[reference]\nstroke = 1\nduration = -1\n", r"duration must be .*pos"),
    ("p.toml", _PLANT + "[reference]\nstroke=1\nduration=1\norder=6\n", r"order must be odd"),
    ("p.toml", _PLANT + "[reference]\nstroke=1\nduration=1\nspeed=1\n", r"unknown key\(s\) spe"),
    ("p.toml", _PLANT + '[reference]\nfile = "nope.csv"\nstroke = 1\n', r"either file"),
    ("p.toml", _PLANT + "[design]\nT_u = -1e-3\n", r"T_u must be a positive finite number"),
    ("p.toml", _PLANT + '[design]\nT_u = "fast"\n', r"T_u must be a number in s"),
    ("p.toml", _PLANT + "[design]\nindices = [1.5, 0.5]\n", r"indices must be a list of int"),
    ("p.npz", b"not a zip archive", r"not a readable \.npz archive"),
    ("p.mat", b"not a mat file at all, really not", r"not a readable MATLAB \.mat file"),
]


@pytest.mark.parametrize(("name", "text", "match"), BAD_PLANT_FILES)
def test_bad_plant_files(tmp_path, name, text, match):
    _assert_bad_file(read_design_file, tmp_path, name, text, match)


def test_bad_npz_and_mat_contents(tmp_path):
    path = tmp_path / "p.npz"
    np.savez(path, A=np.eye(2), B=np.ones((2, 1)))
    with pytest.raises(FileFormatError, match=r"missing C in the file"):
        read_plant(path)
    np.savez(path, A=np.eye(2), B=np.ones((2, 1)), C=np.ones((1, 2)), inputs=np.array([{}]))
    with pytest.raises(FileFormatError, match=r"pickled objects"):
        read_plant(path)
    np.savez(path, A=np.array([["a", "b"], ["c", "d"]]), B=np.ones((2, 1)), C=np.ones((1, 2)))
    with pytest.raises(FileFormatError, match=r"A must be a real numeric matrix"):
        read_plant(path)
    mat = tmp_path / "p.mat"
    scipy.io.savemat(mat, {"A": np.eye(2), "C": np.ones((1, 2))})
    with pytest.raises(FileFormatError, match=r"missing B"):
        read_plant(mat)


def test_missing_plant_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_plant(tmp_path / "absent.toml")


def test_toml_reference_file_is_relative_to_the_toml(tmp_path):
    shutil.copy(EXAMPLES / "reference.csv", tmp_path / "knots.csv")
    text = (EXAMPLES / "stage.toml").read_text()
    start, end = text.index("[reference]"), text.index("[design]")
    text = text[:start] + '[reference]\nfile = "knots.csv"\n\n' + text[end:]
    path = _write(tmp_path, "stage.toml", text)
    source = read_design_file(path)
    expected = read_reference_csv(EXAMPLES / "reference.csv")
    np.testing.assert_array_equal(source.reference.coefficients, expected.coefficients)
    # a reference whose outputs are not the plant's is refused
    (tmp_path / "knots.csv").write_text("t,a,b\n0,0,0\n1,1,1\n")
    with pytest.raises(FileFormatError, match=r"outputs \['a', 'b'\] differ from the plant"):
        read_design_file(path)


# ---- references -------------------------------------------------------------------------
def test_one_piece_knot_table_is_the_point_to_point_move(tmp_path):
    # independent reference: the closed-form rest-to-rest polynomial of mrff.point_to_point
    path = _write(
        tmp_path,
        "move.csv",
        "# a comment\nt,x,x:d1,x:d2,x:d3\n0,0,0,0,0\n0.02,1e-4,0,0,0\n",
    )
    reference = read_reference_csv(path)
    expected = point_to_point(1e-4, 0.02, order=7)
    t = np.linspace(-0.005, 0.025, 301)
    for k in range(8):
        exact = expected(t, derivative=k)
        np.testing.assert_allclose(
            reference(t, derivative=k), exact, rtol=1e-12, atol=1e-12 * np.abs(exact).max()
        )
    assert reference.names == ("x",) and reference.degree == 7


def _knot_rows(path) -> np.ndarray:
    lines = [line for line in Path(path).read_text().splitlines() if not line.startswith("#")]
    return np.array([[float(x) for x in line.split(",")] for line in lines[1:]])


def test_example_knot_table_matches_its_rows():
    reference = read_reference_csv(EXAMPLES / "reference.csv")
    table = _knot_rows(EXAMPLES / "reference.csv")
    assert reference.names == ("x_m", "theta_y")
    np.testing.assert_array_equal(reference.breakpoints, table[:, 0])
    for j, t in enumerate(table[:, 0]):
        side = "left" if j == table.shape[0] - 1 else "right"
        derivatives = reference.derivatives_at(t, 4, side=side)  # (4, 2)
        expected = table[j, 1:].reshape(2, 4).T
        scale = 1e-4 / 0.01 ** np.arange(4)
        np.testing.assert_allclose(
            derivatives / scale[:, None], expected / scale[:, None], rtol=0, atol=1e-11
        )
    assert np.all(reference.continuity[1:-1] >= 3)
    assert reference.starts_at_rest()


def test_reference_csv_round_trip(tmp_path):
    rng = np.random.default_rng(5)
    knots = np.array([0.0, 0.004, 0.011, 0.02])
    from scipy.interpolate import BPoly

    parts = []
    for r in (3, 2):  # different derivative counts per output
        # derivative k on its natural scale for a 1e-4 move over ~5 ms
        derivatives = rng.standard_normal((knots.size, r + 1)) * 1e-4 / 0.005 ** np.arange(r + 1)
        derivatives[0, 1:] = derivatives[-1, 1:] = 0.0
        parts.append(Reference.from_ppoly(BPoly.from_derivatives(knots, derivatives)))
    reference = Reference.stack(parts, names=["p", "q"])
    path = write_reference_csv(tmp_path / "ref.csv", reference)
    header = path.read_text().splitlines()[1]
    assert header == "t,p,p:d1,p:d2,p:d3,q,q:d1,q:d2"  # q has degree 5: two derivatives
    again = read_reference_csv(path)
    t = np.linspace(-0.001, 0.021, 221)
    for k in range(6):
        exact = reference(t, derivative=k)
        scale = np.abs(exact).max(axis=0)
        np.testing.assert_allclose(again(t, derivative=k) / scale, exact / scale, atol=1e-12)
    # writing the read-back reference gives the same knot data to the last digits
    second = write_reference_csv(tmp_path / "ref2.csv", again)
    first_rows, second_rows = _knot_rows(path), _knot_rows(second)
    scale = np.abs(first_rows).max(axis=0)
    np.testing.assert_allclose(second_rows / scale, first_rows / scale, rtol=0, atol=1e-10)


def test_reference_csv_round_trip_with_default_control_names(tmp_path):
    # python-control names outputs y[0], y[1] when a file gives no names: brackets without
    # a space before them are part of the name, not a unit
    reference = Reference.stack(
        [point_to_point(1e-4, 0.01), point_to_point(-2e-5, 0.01)], names=["y[0]", "y[1]"]
    )
    path = write_reference_csv(tmp_path / "ref.csv", reference)
    assert path.read_text().splitlines()[1] == "t,y[0],y[0]:d1,y[0]:d2,y[0]:d3,y[1]," + ",".join(
        f"y[1]:d{k}" for k in (1, 2, 3)
    )
    again = read_reference_csv(path)
    assert again.names == ("y[0]", "y[1]")
    t = np.linspace(-0.001, 0.011, 97)
    for k in range(4):
        exact = reference(t, derivative=k)
        scale = np.abs(exact).max(axis=0)
        np.testing.assert_allclose(again(t, derivative=k) / scale, exact / scale, atol=1e-12)


@pytest.mark.parametrize(
    ("header", "names"),
    [
        ("t [s],y[0] [m],y[0]:d1 [m/s],y[1]", ("y[0]", "y[1]")),  # unit after a space
        ("t,x_m [m],x_m:d1,theta[1]", ("x_m", "theta[1]")),
        ("t, a ,a:d1  [m/s] ,b", ("a", "b")),  # white space around cells is ignored
    ],
)
def test_reference_header_names_and_units(tmp_path, header, names):
    path = tmp_path / "r.csv"
    columns = header.count(",") + 1
    path.write_text(header + "\n" + ",".join(["0"] * columns) + "\n" + ",".join(["1"] * columns))
    assert read_reference_csv(path).names == names


def test_write_reference_refuses_what_a_knot_table_cannot_hold(tmp_path):
    # a ramp up and a jump down at t = 1: the value itself is discontinuous
    rough = Reference(np.array([0.0, 1.0, 2.0]), np.array([[1.0, 0.0], [0.0, 5.0]]))
    with pytest.raises(ParameterError, match=r"'y\[0\]' is only C\^-1 at a break point"):
        write_reference_csv(tmp_path / "r.csv", rough)
    with pytest.raises(ParameterError, match=r"cannot represent the degree 7 pieces"):
        write_reference_csv(tmp_path / "r.csv", point_to_point(1.0, 1.0), derivatives=2)
    for bad in ("x m", "x:1"):
        with pytest.raises(ParameterError, match=rf"output name '{bad}' cannot head a knot"):
            write_reference_csv(tmp_path / "r.csv", point_to_point(1.0, 1.0, names=[bad]))
    assert not list(tmp_path.iterdir())


_KNOTS = "0,0,0\n1,1,0\n"
BAD_REFERENCE_FILES = [
    ("r.txt", "t,x\n0,0\n1,1\n", r"unknown extension '\.txt'.*expected one of \.csv"),
    ("r.csv", "# only a comment\n", r"is empty"),
    ("r.csv", "time,x,x:d1\n" + _KNOTS, r"header must start with 't'"),
    ("r.csv", "t\n0\n1\n", r"names no output"),
    ("r.csv", "t,x,x:d2\n" + _KNOTS, r"'x:d2' is out of order: expected 'x:d1'"),
    ("r.csv", "t,x:d1,x\n" + _KNOTS, r"'x:d1' is out of order"),
    ("r.csv", "t,x,x\n" + _KNOTS, r"output 'x' appears twice"),
    ("r.csv", "t,x,x:d1\n0,0,0\n1,1\n", r"data row 2 has 2 fields, expected 3"),
    ("r.csv", "t,x,x:d1\n0,0,0\n1,one,0\n", r"data row 2 has a non-numeric field"),
    ("r.csv", "t,x,x:d1\n0,0,0\n1,nan,0\n", r"contains NaN or infinity"),
    ("r.csv", "t,x,x:d1\n0,0,0\n", r"at least two knot rows, got 1"),
    ("r.csv", "t,x,x:d1\n0,0,0\n1,1,0\n1,2,0\n", r"increase strictly; knot 3"),
]


@pytest.mark.parametrize(("name", "text", "match"), BAD_REFERENCE_FILES)
def test_bad_reference_files(tmp_path, name, text, match):
    _assert_bad_file(read_reference_csv, tmp_path, name, text, match)


# ---- feedforward tables -----------------------------------------------------------------
@pytest.mark.parametrize("extension", [".csv", ".npz"])
def test_table_round_trip_is_exact(tmp_path, signal, extension):
    path = write_feedforward(tmp_path / f"u{extension}", signal, input_units=["N", "N", "N m"])
    back = read_feedforward(path)
    np.testing.assert_array_equal(back.values, signal.values)
    np.testing.assert_array_equal(back.times, signal.times)
    assert back.T_u == signal.T_u
    assert back.samples_per_frame == 3
    assert back.input_names == signal.input_names


def test_csv_header_has_names_and_units(tmp_path, signal):
    path = write_feedforward(tmp_path / "u.csv", signal, input_units=["N", "N", "N m"])
    lines = path.read_text().splitlines()
    assert "t [s],f_x [N],f_y [N],tau_z [N m]" in lines
    assert "# T_u = 0.0002" in lines and "# samples_per_frame = 3" in lines
    npz = np.load(write_feedforward(tmp_path / "u.npz", signal, input_units=["N", "N", "N m"]))
    assert list(npz["input_units"]) == ["N", "N", "N m"]


def test_mat_table_is_simulink_from_file_layout(tmp_path, signal):
    path = write_feedforward(tmp_path / "u.mat", signal, name="u_ff")
    contents = {k: v for k, v in scipy.io.loadmat(path).items() if not k.startswith("__")}
    assert list(contents) == ["u_ff"]  # one variable: From File has no choice to make
    table = contents["u_ff"]
    K, m = signal.values.shape
    assert table.shape == (1 + m, K + 1) and table.dtype == np.float64
    np.testing.assert_array_equal(table[0, :K], signal.times)  # first row: time
    np.testing.assert_array_equal(table[1:, :K], signal.values.T)  # then one row per input
    assert table[0, K] == signal.times[0] + K * signal.T_u  # end of the last hold interval
    # the closing column repeats the last held values: "Hold final value" keeps them
    np.testing.assert_array_equal(table[1:, K], signal.values[-1])
    assert np.all(np.diff(table[0]) > 0.0)
    back = read_feedforward(path, T_u=signal.T_u)
    np.testing.assert_array_equal(back.values, signal.values)
    np.testing.assert_array_equal(back.times, signal.times)


@pytest.mark.parametrize("tail", ["repeated", "zeros"])
def test_mat_table_reader_drops_only_the_closing_column(tmp_path, tail):
    # the last two samples are equal: only the closing column may be dropped, not a sample
    values = np.array([[1.0, -2.0], [3.0, 0.5], [3.0, 0.5]])
    signal = FeedforwardSignal.from_array(values, T_u=1e-3, t0=-2e-3)
    path = write_feedforward(tmp_path / "u.mat", signal)
    if tail == "zeros":  # the closing column (t_K, 0) of tables from earlier mrff versions
        table = scipy.io.loadmat(path)["u_ff"]
        table[1:, -1] = 0.0
        scipy.io.savemat(path, {"u_ff": table})
    back = read_feedforward(path, T_u=1e-3)
    np.testing.assert_array_equal(back.values, values)
    np.testing.assert_array_equal(back.times, signal.times)


def test_mat_table_infers_t_u_from_time_row(tmp_path):
    values = np.arange(1.0, 41.0).reshape(20, 2)
    signal = FeedforwardSignal.from_array(values, T_u=1e-3)
    back = read_feedforward(write_feedforward(tmp_path / "u.mat", signal))
    np.testing.assert_allclose(back.T_u, 1e-3, rtol=1e-14)
    np.testing.assert_array_equal(back.values, values)


def _parse_header(text: str):
    defines = dict(re.findall(r"^#define (\w+) (\S+)$", text, flags=re.M))
    arrays = {}
    for name, body in re.findall(r"static const double (\w+)\[[^=]*= \{(.*?)\n\};", text, re.S):
        numbers = re.findall(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", body)
        arrays[name] = np.array([float(x) for x in numbers])
    return defines, arrays


def test_c_header_parsed_back_is_exact(tmp_path, signal):
    path = write_feedforward(tmp_path / "u.h", signal, input_units=["N", "N", "N m"])
    text = path.read_text()
    defines, arrays = _parse_header(text)
    K, m = signal.values.shape
    assert defines["U_FF_K"] == str(K) and defines["U_FF_M"] == str(m)
    assert float(defines["U_FF_T_U"]) == signal.T_u
    assert defines["U_FF_SAMPLES_PER_FRAME"] == "3"
    assert "#ifndef MRFF_U_FF_H" in text and "#endif /* MRFF_U_FF_H */" in text
    assert "tau_z [N m]" in text
    np.testing.assert_array_equal(arrays["u_ff_times"], signal.times)
    np.testing.assert_array_equal(arrays["u_ff_values"].reshape(K, m), signal.values)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")
def test_c_header_compiles_and_reads_back_exactly(tmp_path, signal):
    write_feedforward(tmp_path / "table.h", signal, name="ff_table")
    program = tmp_path / "dump.c"
    program.write_text(
        '#include <stdio.h>\n#include "table.h"\n#include "table.h"  /* guard */\n'
        "int main(void) {\n"
        '  printf("%d %d %.17g %d\\n", FF_TABLE_K, FF_TABLE_M, FF_TABLE_T_U,\n'
        "         FF_TABLE_SAMPLES_PER_FRAME);\n"
        "  for (int k = 0; k < FF_TABLE_K; ++k) {\n"
        '    printf("%.17g", ff_table_times[k]);\n'
        '    for (int l = 0; l < FF_TABLE_M; ++l) printf(" %.17g", ff_table_values[k][l]);\n'
        '    printf("\\n");\n  }\n  return 0;\n}\n'
    )
    binary = tmp_path / "dump"
    subprocess.run(
        ["gcc", "-std=c99", "-Wall", "-Werror", "-o", str(binary), str(program)],
        check=True,
        capture_output=True,
    )
    lines = subprocess.run([str(binary)], check=True, capture_output=True, text=True).stdout
    first, *rows = lines.splitlines()
    K, m, T_u, N = first.split()
    assert (int(K), int(m), float(T_u), int(N)) == (37, 3, signal.T_u, 3)
    table = np.array([[float(x) for x in row.split()] for row in rows])
    np.testing.assert_array_equal(table[:, 0], signal.times)
    np.testing.assert_array_equal(table[:, 1:], signal.values)


def test_written_file_has_ordinary_permissions(tmp_path, signal):
    path = write_feedforward(tmp_path / "u.csv", signal)
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask


def test_failed_rename_leaves_no_file(tmp_path, signal, monkeypatch):
    calls = fail_replace_at(monkeypatch, 3)
    paths = [tmp_path / f"u.{ext}" for ext in ("csv", "npz", "mat", "h")]
    with pytest.raises(OSError, match="No space left"):
        write_feedforward_tables(paths, signal)
    assert len(calls) == 3  # two files were in place before the failure: both removed
    assert list(tmp_path.iterdir()) == []


def test_failed_serialization_leaves_no_file(tmp_path, signal, monkeypatch):
    def broken(*args):
        raise RuntimeError("serializer broke")

    monkeypatch.setitem(tables._TABLE_WRITERS, ".h", broken)
    paths = [tmp_path / "u.csv", tmp_path / "u.h"]
    with pytest.raises(RuntimeError, match="serializer broke"):
        write_feedforward_tables(paths, signal)
    assert list(tmp_path.iterdir()) == []


def test_failed_temporary_write_leaves_no_file(tmp_path, signal, monkeypatch):
    def failing_fsync(descriptor):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(atomic.os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="Input/output error"):
        write_feedforward(tmp_path / "u.npz", signal)
    assert list(tmp_path.iterdir()) == []


def test_existing_table_is_replaced_only_on_success(tmp_path, signal, monkeypatch):
    target = tmp_path / "u.csv"
    target.write_text("old contents")
    monkeypatch.setattr(atomic.os, "fsync", lambda descriptor: (_ for _ in ()).throw(OSError()))
    with pytest.raises(OSError):
        write_feedforward(target, signal)
    assert target.read_text() == "old contents"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["u.csv"]


def _old_tables(tmp_path, existing):
    """Targets u.csv, u.npz, u.mat, u.h; those in ``existing`` are made with old contents."""
    paths = [tmp_path / f"u.{ext}" for ext in ("csv", "npz", "mat", "h")]
    old = {}
    for path in paths:
        if path.suffix[1:] in existing:
            old[path.name] = f"previous {path.name}".encode()
            path.write_bytes(old[path.name])
    return paths, old


# every os.replace of a write over four existing targets: each is moved aside, then placed
@pytest.mark.parametrize("call", range(1, 9))
def test_failed_rename_keeps_the_previous_files(tmp_path, signal, monkeypatch, call):
    paths, old = _old_tables(tmp_path, {"csv", "npz", "mat", "h"})
    calls = fail_replace_at(monkeypatch, call)
    with pytest.raises(OSError, match="No space left"):
        write_feedforward_tables(paths, signal)
    assert len(calls) >= call
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old  # no backup is left


@pytest.mark.parametrize("call", range(1, 7))
def test_failed_rename_with_some_files_existing(tmp_path, signal, monkeypatch, call):
    # csv and mat exist (2 renames each), npz and h are new (1 rename each)
    paths, old = _old_tables(tmp_path, {"csv", "mat"})
    fail_replace_at(monkeypatch, call)
    with pytest.raises(OSError, match="No space left"):
        write_feedforward_tables(paths, signal)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old


def test_successful_write_over_existing_files_leaves_no_backup(tmp_path, signal):
    paths, old = _old_tables(tmp_path, {"csv", "h"})
    os.chmod(paths[0], 0o640)
    write_feedforward_tables(paths, signal)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["u.csv", "u.h", "u.mat", "u.npz"]
    np.testing.assert_array_equal(read_feedforward(paths[0]).values, signal.values)
    assert paths[3].read_bytes() != old["u.h"]
    assert paths[0].stat().st_mode & 0o777 == 0o640  # the replaced file's mode is kept


BAD_WRITES = [
    ({"path": "u.xlsx"}, FileFormatError, r"unknown extension '\.xlsx'.*\.csv, \.npz, \.mat"),
    ({"input_units": ["N"]}, ParameterError, r"input_units has 1 entries for a signal with 3"),
    ({"name": "u-ff"}, ParameterError, r"name must be a C/MATLAB identifier"),
    ({"signal": np.zeros((3, 2))}, MRFFTypeError, r"signal must be a FeedforwardSignal"),
]


@pytest.mark.parametrize(("change", "error", "match"), BAD_WRITES)
def test_bad_writes_write_nothing(tmp_path, signal, change, error, match):
    arguments = {"path": "u.h", "signal": signal, "input_units": None, "name": "u_ff"}
    arguments.update(change)
    with pytest.raises(error, match=match):
        write_feedforward(
            tmp_path / arguments["path"],
            arguments["signal"],
            input_units=arguments["input_units"],
            name=arguments["name"],
        )
    assert list(tmp_path.iterdir()) == []


BAD_TABLES = [
    ("u.h", "#define U_FF_K 1\n", r"unknown extension '\.h'.*to read"),
    ("u.csv", "t [s],f\n0,1\n", r"one row only: give T_u"),
    ("u.csv", "t [s]\n0\n1\n", r"needs a time column, at least one input column"),
    ("u.csv", "# T_u = fast\nt,f\n0,1\n1,2\n", r"bad '# T_u = fast' comment: expected a number"),
    ("u.csv", "t,f\n0,1\n1,2\n3,4\n", r"must be the uniform grid"),
]


@pytest.mark.parametrize(("name", "text", "match"), BAD_TABLES)
def test_bad_tables(tmp_path, name, text, match):
    _assert_bad_file(read_feedforward, tmp_path, name, text, match)


def test_bad_npz_and_mat_tables(tmp_path):
    path = tmp_path / "u.npz"
    np.savez(path, times=np.arange(3.0))
    with pytest.raises(FileFormatError, match=r"missing values"):
        read_feedforward(path)
    mat = tmp_path / "u.mat"
    scipy.io.savemat(mat, {"a": np.ones((2, 3)), "b": np.ones((2, 3))})
    with pytest.raises(FileFormatError, match=r"expected one \(1 \+ m\) x K matrix"):
        read_feedforward(mat)
