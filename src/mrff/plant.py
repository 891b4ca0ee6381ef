"""Plants: one normalizer for what users pass, balanced realization, invariant zeros, ZOH.

Every public function of mrff that takes a plant calls :func:`as_plant`, which accepts a
python-control ``StateSpace``, a scipy ``StateSpace`` or an ``(A, B, C)`` / ``(A, B, C, D)``
tuple, checks it, and returns a python-control ``StateSpace`` with labelled signals. The
realization is never changed: the matrices of the result are copies of the user's.
"""

from __future__ import annotations

import functools
import re
import sys
import threading
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from mrff._validate import finite_array, positive_scalar, read_only, relative_tolerance
from mrff.errors import (
    ContinuousTimeError,
    DimensionError,
    MRFFTypeError,
    NonFiniteError,
    ParameterError,
    UnsupportedPlantError,
)
from mrff.numerics.staircase import content_key, register_memo

if TYPE_CHECKING:  # python-control and scipy.signal load only when a plant is built
    import control
    import scipy.signal

__all__ = [
    "MAX_PERIOD_NORM",
    "BalancedRealization",
    "PlantLike",
    "as_plant",
    "balanced_realization",
    "check_period",
    "invariant_zeros",
    "plant_matrices",
    "same_realization",
    "zoh",
    "zoh_matrices",
]


#: What every function of mrff that takes a plant accepts (see :func:`as_plant`): a
#: python-control or scipy ``StateSpace``, or the matrices ``(A, B, C)`` / ``(A, B, C, D)``.
PlantLike: TypeAlias = (
    "control.StateSpace | scipy.signal.StateSpace | tuple[ArrayLike, ArrayLike, ArrayLike]"
    " | tuple[ArrayLike, ArrayLike, ArrayLike, ArrayLike]"
    " | list[ArrayLike]"
)

_SIGNAL_KINDS = {"u": "inputs", "y": "outputs", "x": "states"}

#: python-control's rule for signal and system names (no '.'), as its own regular expression
_DOTTED = re.compile(r".*\.")

#: Largest ``T ||A||_1`` (``A`` balanced, :func:`mrff.numerics.staircase.balance`) a ZOH
#: discretization accepts. Beyond it the period is far outside the plant's time scales:
#: ``expm`` needs more than ~27 squarings, a stable plant's ``expm(A T)`` is zero to
#: round-off, an unstable one's overflows, and integrators give ``Gamma ~ T^n``.
MAX_PERIOD_NORM = 1e8


def _labels(labels, count: int, prefix: str) -> list[str]:
    kind = _SIGNAL_KINDS[prefix]
    if labels is None:
        return [f"{prefix}[{i}]" for i in range(count)]
    if isinstance(labels, (str, bytes)):
        raise MRFFTypeError(
            f"{kind} must be a sequence of names, got the string {labels!r}; give a list, "
            f"e.g. [{labels!r}]"
        )
    try:
        labels = list(labels)
    except TypeError as error:
        raise MRFFTypeError(
            f"{kind} must be a sequence of names, got {type(labels).__name__}"
        ) from error
    for label in labels:
        if not isinstance(label, str):
            raise MRFFTypeError(f"{kind}: every name must be a string, got {label!r}")
        if _DOTTED.match(label):  # python-control's own rule, else its bare ValueError
            raise ParameterError(
                f"{kind}: the name {label!r} holds a '.', which python-control does not allow "
                "in signal names; use another character such as '_'"
            )
    if len(labels) != count:
        raise DimensionError(
            f"{kind}: {len(labels)} names given but the plant has {count} {kind}; give one "
            "name per signal"
        )
    if len(set(labels)) != len(labels):  # one pass; the names only for the message
        duplicates = sorted({label for label in labels if labels.count(label) > 1})
        raise ParameterError(
            f"{kind} has repeated names {duplicates}; names must differ (got {labels})"
        )
    return labels


def _check_timebase(plant, control_module) -> None:
    """Refuse a python-control plant that is not continuous-time (``dt=0``)."""
    if plant.dt is None:
        raise ContinuousTimeError(
            "plant has dt=None, which python-control treats as an unspecified timebase "
            "(continuous or discrete); mrff needs a continuous-time model: create it "
            "with dt=0 (control.ss(A, B, C, D, 0))"
        )
    if control_module.isdtime(plant, strict=True):
        raise ContinuousTimeError(
            f"plant is discrete-time (dt={plant.dt}); mrff needs the continuous-time model"
        )


def _normalized(plant, *, inputs=None, outputs=None, states=None, name=None, copy=True):
    """The checked ``(A, B, C, D)`` and the labels of :func:`as_plant`, without building
    a python-control object (slow: ~0.2 ms). The matrices are fresh float arrays; with
    ``copy=False`` they are for reading only (the user's own where they are float arrays
    already, or the read-only ones of :class:`_CheckedPlants` for a plant checked before)."""
    if name is not None and not isinstance(name, str):
        raise MRFFTypeError(f"name must be a string, got {type(name).__name__} {name!r}")
    if name is not None and _DOTTED.match(name):  # python-control's own rule
        raise ParameterError(
            f"name {name!r} holds a '.', which python-control does not allow in system "
            "names; use another character such as '_'"
        )
    # python-control and scipy.signal are not imported to test the type: a plant of theirs
    # can only exist if its module is already loaded
    control_module = sys.modules.get("control")
    scipy_signal = sys.modules.get("scipy.signal")
    if control_module is not None and isinstance(plant, control_module.StateSpace):
        _check_timebase(plant, control_module)
        if inputs is None and outputs is None and states is None and name is None:
            known = _CHECKED_PLANTS.get(plant)
            if known is not None:  # the checks passed for exactly these matrices
                A, B, C, D = known.matrices
                if copy:
                    A, B, C, D = A.copy(), B.copy(), C.copy(), D.copy()
                return A, B, C, D, *(list(labels) for labels in known.labels), known.name
        matrices = (plant.A, plant.B, plant.C, plant.D)
        inputs = inputs if inputs is not None else plant.input_labels
        outputs = outputs if outputs is not None else plant.output_labels
        states = states if states is not None else plant.state_labels
        name = name if name is not None else plant.name
    elif scipy_signal is not None and isinstance(plant, scipy_signal.StateSpace):
        if plant.dt is not None:
            raise ContinuousTimeError(
                f"plant is discrete-time (dt={plant.dt}); mrff needs the continuous-time model"
            )
        matrices = (plant.A, plant.B, plant.C, plant.D)
    elif isinstance(plant, (tuple, list)) and len(plant) in (3, 4):
        matrices = tuple(plant)
    elif (control_module is not None and isinstance(plant, control_module.TransferFunction)) or (
        scipy_signal is not None and isinstance(plant, scipy_signal.TransferFunction)
    ):
        raise MRFFTypeError(
            "plant is a transfer function; mrff works in state space: convert it with "
            "control.ss(...) or, better, build the state space model from the physics"
        )
    else:
        raise MRFFTypeError(
            "plant must be a control.StateSpace, a scipy.signal.StateSpace or an (A, B, C) or "
            f"(A, B, C, D) tuple, got {type(plant).__name__}"
        )
    A, B, C, D = _check_matrices(*matrices, copy=copy)
    return A, B, C, D, inputs, outputs, states, name


def as_plant(
    plant: PlantLike,
    *,
    inputs=None,
    outputs=None,
    states=None,
    name: str | None = None,
) -> control.StateSpace:
    """Normalize a continuous-time plant to a labelled python-control ``StateSpace``.

    Parameters
    ----------
    plant : control.StateSpace, scipy.signal.StateSpace or tuple
        The plant, as a python-control or scipy state space object, or as a tuple
        ``(A, B, C)`` or ``(A, B, C, D)`` of arrays of shapes ``(n, n)``, ``(n, m)``,
        ``(p, n)`` and ``(p, m)``.
    inputs, outputs, states : sequence of str, optional
        Signal names. By default the names of a python-control plant are kept and other
        plants get ``u[i]``, ``y[i]`` and ``x[i]``.
    name : str, optional
        The system name.

    Returns
    -------
    control.StateSpace
        A continuous-time (``dt=0``) copy with the same matrices: the realization is not
        changed.

    Raises
    ------
    MRFFTypeError
        If ``plant`` is not one of the accepted types (a transfer function, for example).
    DimensionError
        If the matrices do not fit together.
    NonFiniteError
        If a matrix contains NaN or infinity.
    ContinuousTimeError
        If the plant is discrete-time.
    """
    return _plant_and_matrices(plant, inputs=inputs, outputs=outputs, states=states, name=name)[0]


@dataclass(frozen=True)
class _CheckedPlant:
    """What :func:`_checked_plant` found for a plant: its checked matrices (read-only
    float copies), its checked ``(inputs, outputs, states)`` names and its name, with what
    they were checked from (the dtype, shape and bytes of the plant's own matrices and
    its names), to tell whether the plant has changed since."""

    matrices: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    labels: tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]
    name: str | None
    sources: tuple[tuple[np.dtype, tuple[int, ...], bytes], ...]

    @functools.cached_property
    def key(self) -> tuple:
        """:func:`~mrff.numerics.staircase.content_key` of ``A, B, C, D`` (made once)."""
        return content_key(*self.matrices)

    @functools.cached_property
    def design_key(self) -> tuple:
        """:func:`~mrff.numerics.staircase.content_key` of ``A, B, C`` (made once)."""
        return content_key(*self.matrices[:3])

    def describes(self, plant) -> bool:
        """True when ``plant`` still holds exactly what was checked (bit for bit)."""
        try:
            sources = tuple(
                (matrix.dtype, matrix.shape, matrix.tobytes())
                for matrix in (plant.A, plant.B, plant.C, plant.D)
            )
        except AttributeError:  # a matrix replaced by something that is not an array
            return False
        return (
            sources == self.sources
            and plant.name == self.name
            and (tuple(plant.input_labels), tuple(plant.output_labels), tuple(plant.state_labels))
            == self.labels
        )


class _CheckedPlants:
    """The python-control plants checked lately (the last :data:`_CHECKED_PLANTS_KEPT`),
    each with its :class:`_CheckedPlant`. A chain such as ``state_trajectory`` ->
    ``MultirateFeedforward`` -> ``simulate`` passes one plant object three times: the
    second and third calls compare it bit for bit with what the first checked instead of
    checking its matrices and names again. A plant whose matrices or names were changed in
    place is checked anew. Plants are held weakly (by identity, a weak reference telling a
    dead plant from a new one at its address). Forgotten by
    :func:`mrff.numerics.staircase.clear_memos`."""

    def __init__(self, size: int) -> None:
        self._size = size
        self._entries: dict[int, tuple[weakref.ref, _CheckedPlant]] = {}
        self._lock = threading.Lock()
        register_memo(self)

    def get(self, plant) -> _CheckedPlant | None:
        """The record of ``plant`` if it still describes it, else None."""
        entry = self._entries.get(id(plant))  # one dict lookup: atomic, no lock needed
        if entry is None or entry[0]() is not plant:
            return None
        return entry[1] if entry[1].describes(plant) else None

    def put(self, plant, checked: _CheckedPlant) -> None:
        try:
            reference = weakref.ref(plant)
        except TypeError:  # not weakly referable: not remembered
            return
        with self._lock:
            self._entries.pop(id(plant), None)
            while len(self._entries) >= self._size:
                self._entries.pop(next(iter(self._entries)))
            self._entries[id(plant)] = (reference, checked)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)


#: How many plants :data:`_CHECKED_PLANTS` remembers (their matrices are copied there).
_CHECKED_PLANTS_KEPT = 16

_CHECKED_PLANTS = _CheckedPlants(_CHECKED_PLANTS_KEPT)


def _checked_plant(plant: Any, **labels) -> _CheckedPlant:
    """The checks of :func:`as_plant` without building its result: the checked matrices
    (read-only: copy before writing) and names. A python-control plant seen before and
    unchanged (no names given here) is not checked again (:class:`_CheckedPlants`)."""
    control_module = sys.modules.get("control")
    remembered = (
        control_module is not None
        and type(plant) is control_module.StateSpace
        and not any(value is not None for value in labels.values())
    )
    if remembered:
        known = _CHECKED_PLANTS.get(plant)
        if known is not None:
            _check_timebase(plant, control_module)  # not part of the record: re-checked
            return known
    A, B, C, D, inputs, outputs, states, name = _normalized(plant, copy=False, **labels)
    n, m = B.shape
    p = C.shape[0]
    checked = _CheckedPlant(
        matrices=(read_only(A), read_only(B), read_only(C), read_only(D)),
        labels=(
            tuple(_labels(inputs, m, "u")),
            tuple(_labels(outputs, p, "y")),
            tuple(_labels(states, n, "x")),
        ),
        name=name,
        sources=tuple(
            (matrix.dtype, matrix.shape, matrix.tobytes())
            for matrix in (plant.A, plant.B, plant.C, plant.D)
        )
        if remembered
        else (),
    )
    if remembered and checked.describes(plant):
        _CHECKED_PLANTS.put(plant, checked)
    return checked


def _plant_and_matrices(plant: PlantLike, **labels):
    """:func:`as_plant` and :func:`plant_matrices` of its result at once (the matrices
    checked once): ``(normalized, (A, B, C, D), checked)``, the matrices copies of their
    own, ``checked`` the :class:`_CheckedPlant` (its content keys made once per plant)."""
    checked = _checked_plant(plant, **labels)
    A, B, C, D = checked.matrices
    input_labels, output_labels, state_labels = (list(names) for names in checked.labels)
    import control

    matrices = (A.copy(), B.copy(), C.copy(), D.copy())
    owned = (A.copy(), B.copy(), C.copy(), D.copy())
    if _copyable(plant, control):
        normalized = _statespace_copy(
            plant, owned, (input_labels, output_labels, state_labels), checked.name
        )
    else:
        normalized = control.ss(
            *owned,
            inputs=input_labels,
            outputs=output_labels,
            states=state_labels,
            name=checked.name,
        )
    return normalized, matrices, checked


#: The attributes of a python-control ``StateSpace`` (0.10) that :func:`_statespace_copy`
#: sets; a plant with any other set (another python-control version) is rebuilt by
#: ``control.ss`` instead.
_STATESPACE_ATTRIBUTES = frozenset(
    {
        "A",
        "B",
        "C",
        "D",
        "_current_params",
        "_repr_format",
        "dt",
        "input_index",
        "name",
        "ninputs",
        "noutputs",
        "nstates",
        "outfcn",
        "output_index",
        "params",
        "state_index",
        "updfcn",
    }
)


def _copyable(plant, control) -> bool:
    """True when ``plant`` is a python-control ``StateSpace`` (exactly, of the attributes
    :func:`_statespace_copy` knows) and ``control.ss`` would make a continuous-time
    plant (its default timebase is 0)."""
    default_dt = control.config.defaults.get("control.default_dt", 0)
    return (
        type(plant) is control.StateSpace
        and plant.__dict__.keys() == _STATESPACE_ATTRIBUTES
        and not isinstance(default_dt, bool)
        and default_dt == 0
    )


def _statespace_copy(plant, matrices, labels, name):
    """What ``control.ss(A, B, C, D, inputs=..., outputs=..., states=..., name=...)``
    builds, for the checked copies ``matrices`` of a python-control plant, without its
    constructor (~0.2 ms: it re-checks the matrices and re-parses the names that the
    plant already holds): the same attributes, index maps of the names, no parameters,
    and update / output functions of the copy's own matrices."""
    A, B, C, D = matrices
    inputs, outputs, states = labels
    copy = object.__new__(type(plant))
    copy.__dict__.update(
        A=A,
        B=B,
        C=C,
        D=D,
        _current_params={},
        _repr_format=None,
        dt=0,
        input_index={label: index for index, label in enumerate(inputs)},
        name=name,
        ninputs=B.shape[1],
        noutputs=C.shape[0],
        nstates=A.shape[0],
        output_index={label: index for index, label in enumerate(outputs)},
        params={},
        state_index={label: index for index, label in enumerate(states)},
    )
    # as python-control defines them: x' = A x + B u and y = C x + D u of this object
    copy.updfcn = lambda t, x, u, params: copy.A @ np.atleast_1d(x) + copy.B @ np.atleast_1d(u)
    copy.outfcn = lambda t, x, u, params: copy.C @ np.atleast_1d(x) + copy.D @ np.atleast_1d(u)
    return copy


def _real_matrix(value, name: str, copy: bool = True) -> np.ndarray:
    """``finite_array`` that also refuses strings and booleans (numpy would convert them).
    ``copy=False``: a float array is returned itself (for reading only)."""
    if type(value) is np.ndarray and value.dtype == np.float64:  # the common case, fast
        if not np.isfinite(value).all():
            raise NonFiniteError(f"{name} contains NaN or infinity; give finite values")
        return value.copy() if copy else value
    if isinstance(value, (str, bytes)):
        raise MRFFTypeError(f"{name} must be a real numeric array, got the string {value!r}")
    try:
        kind = np.asarray(value).dtype.kind
    except (TypeError, ValueError):
        kind = "O"
    if kind in "bUS" or (
        kind == "O"
        and any(isinstance(entry, (str, bytes, bool, np.bool_)) for entry in _entries(value))
    ):
        raise MRFFTypeError(
            f"{name} must be a real numeric array, got entries of type "
            f"{'bool' if kind == 'b' else 'str'}; give numbers"
        )
    return finite_array(value, name)


def _entries(value):
    """The scalars of a nested sequence (for type checks of ragged input)."""
    if isinstance(value, (list, tuple, np.ndarray)):
        for item in value:
            yield from _entries(item)
    else:
        yield value


def _check_matrices(A, B, C, D=None, *, copy=True):
    A = _real_matrix(A, "A", copy)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise DimensionError(f"A has shape {A.shape} but should be square (n, n)")
    n = A.shape[0]
    if n == 0:
        raise DimensionError("A is empty: the plant needs at least one state")
    B = _real_matrix(B, "B", copy)
    if B.ndim == 1 and B.shape[0] == n:
        B = B.reshape(n, 1)
    if B.ndim != 2 or B.shape[0] != n or B.shape[1] == 0:
        raise DimensionError(f"B has shape {B.shape} but should be ({n}, m) with m >= 1")
    C = _real_matrix(C, "C", copy)
    if C.ndim == 1 and C.shape[0] == n:
        C = C.reshape(1, n)
    if C.ndim != 2 or C.shape[1] != n or C.shape[0] == 0:
        raise DimensionError(f"C has shape {C.shape} but should be (p, {n}) with p >= 1")
    m, p = B.shape[1], C.shape[0]
    if D is None:
        D = np.zeros((p, m))
    D = _real_matrix(D, "D", copy)
    if D.size == 1 and D.shape != (p, m) and float(D.reshape(-1)[0]) == 0.0:
        D = np.zeros((p, m))
    if D.shape != (p, m):
        raise DimensionError(f"D has shape {D.shape} but should be ({p}, {m})")
    return A, B, C, D


def plant_matrices(plant: PlantLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return copies of ``(A, B, C, D)`` of any plant :func:`as_plant` accepts."""
    # the same checks as as_plant, without building the python-control object; the
    # checked matrices are fresh float arrays already
    A, B, C, D = _normalized(plant)[:4]
    return A, B, C, D


def same_realization(first: PlantLike, second: PlantLike, *, rtol: float = 1e-12) -> bool:
    """True when two plants have the same matrices (the same realization), to ``rtol``."""
    # the checks of plant_matrices, without its copies (the matrices are only read)
    for a, b in zip(
        _normalized(first, copy=False)[:4], _normalized(second, copy=False)[:4], strict=True
    ):
        if a.shape != b.shape:
            return False
        scale = max(np.abs(a).max(initial=0.0), np.abs(b).max(initial=0.0), 1e-300)
        if np.abs(a - b).max(initial=0.0) > rtol * scale:
            return False
    return True


def zoh_matrices(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization of ``(A, B)`` over ``T``, eqs. (24)-(25).

    Returns ``(Phi, Gamma)`` with ``Phi = expm(A T)`` and ``Gamma = int_0^T expm(A s) ds B``,
    both read off one matrix exponential of the augmented matrix ``[[A, B], [0, 0]] T``
    (Van Loan), so no inverse of ``A`` is needed and singular ``A`` (integrators) is fine.

    A result that overflows (an unstable plant growing beyond the float range within
    ``T``) is returned as it is (``inf``), for the caller to refuse in its own words
    (:func:`zoh`, :func:`mrff.simulate`, :class:`mrff.MultirateFeedforward` do).

    Raises
    ------
    NonFiniteError
        If ``A T`` or ``B T`` is not finite (the period is too long for the float range),
        where the matrix exponential would fail with a ``LinAlgError``.
    """
    n, m = B.shape
    # expm balances internally (scaling and squaring): exact up to round-off for any T
    # within MAX_PERIOD_NORM of the plant's time scales (check_period)
    augmented = np.zeros((n + m, n + m))
    with np.errstate(over="ignore", invalid="ignore"):
        augmented[:n, :n] = A * T
        augmented[:n, n:] = B * T
    if not np.all(np.isfinite(augmented)):
        raise NonFiniteError(_overflow_message(T))
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is the caller's to word
        exponential = scipy.linalg.expm(augmented)
    return exponential[:n, :n], exponential[:n, n:]


def _overflow_message(T: float) -> str:
    return (
        f"the ZOH discretization over T = {T:g} s overflows (B T or the growth of an "
        "unstable plant over one period exceeds the float range); choose a shorter period"
    )


def check_period(A_balanced: np.ndarray, T: float, name: str) -> None:
    """Refuse a sampling period far outside the plant's time scales.

    Parameters
    ----------
    A_balanced : ndarray of shape (n, n)
        The balanced ``A`` (:func:`mrff.numerics.staircase.balance`), so the test does not depend
        on the states' units.
    T : float
        The period in s.
    name : str
        The parameter's name for the message.

    Raises
    ------
    ParameterError
        If ``T ||A_balanced||_1 >`` :data:`MAX_PERIOD_NORM`.
    """
    norm = float(np.linalg.norm(A_balanced, 1))
    if T * norm > MAX_PERIOD_NORM:
        raise ParameterError(
            f"{name} = {T:g} s is far outside the plant's time scales: {name} ||A|| = "
            f"{T * norm:.3g} (balanced A) exceeds {MAX_PERIOD_NORM:.0e}, where the matrix "
            "exponential of the ZOH discretization is no longer meaningful in double "
            f"precision; the plant's fastest time scale is about {1.0 / norm:.3g} s: choose "
            f"{name} within a few orders of magnitude of it"
        )


def zoh(plant: PlantLike, T: float) -> control.StateSpace:
    """Exact ZOH discretization of a continuous-time plant, eqs. (24)-(26).

    Parameters
    ----------
    plant : plant
        Anything :func:`as_plant` accepts.
    T : float
        Sampling period in s, > 0.

    Returns
    -------
    control.StateSpace
        The discrete-time plant ``x[k+1] = A_s x[k] + B_s u[k]``, ``y[k] = C x[k] + D u[k]``
        with ``dt=T``, the plant's signal names and its system name marked as sampled the
        way ``control.c2d`` marks it (``"stage"`` becomes ``"stage$sampled"``, with
        python-control's ``iosys.sampled_system_name_prefix`` and ``_suffix``).

    Raises
    ------
    ParameterError
        If ``T`` is not positive or far outside the plant's time scales
        (:func:`check_period`).
    NonFiniteError
        If ``T`` is not finite, or the discretization overflows.
    """
    continuous = as_plant(plant)
    T = positive_scalar(T, "T", unit="s")
    A, B, C, _ = plant_matrices(continuous)
    from mrff.numerics.staircase import balance  # the balancing lives with the structural decisions

    check_period(balance(A, B, C).A, T, "T")
    Phi, Gamma = zoh_matrices(A, B, T)
    if not (np.all(np.isfinite(Phi)) and np.all(np.isfinite(Gamma))):
        raise NonFiniteError(
            f"the ZOH discretization over T = {T:g} s overflows (an unstable plant grows "
            "beyond the float range over one period); choose a shorter T"
        )
    import control

    return control.ss(
        Phi,
        Gamma,
        continuous.C,
        continuous.D,
        T,
        inputs=continuous.input_labels,
        outputs=continuous.output_labels,
        states=continuous.state_labels,
        name=_sampled_name(continuous.name),
    )


def _sampled_name(name: str) -> str:
    """The name ``control.c2d`` gives the sampled ``name`` (python-control >= 0.10: prefix
    and suffix from its configuration, ``"$sampled"`` by default)."""
    import control  # (kept local: the module's own import may become lazy)

    defaults = control.config.defaults
    prefix = defaults.get("iosys.sampled_system_name_prefix", "")
    suffix = defaults.get("iosys.sampled_system_name_suffix", "$sampled")
    return f"{prefix}{name}{suffix}"


@dataclass(frozen=True)
class BalancedRealization:
    """A balanced realization and the transformation that produced it.

    Attributes
    ----------
    plant : control.StateSpace
        The balanced plant, ``A_b = T A T^-1``, ``B_b = T B``, ``C_b = C T^-1``.
    hankel_singular_values : ndarray of shape (n,)
        In decreasing order; both Gramians of ``plant`` equal ``diag`` of these.
    transform : ndarray of shape (n, n)
        ``T``, with ``x_balanced = T x``.
    inverse_transform : ndarray of shape (n, n)
        ``T^-1``, with ``x = T^-1 x_balanced``.
    """

    plant: control.StateSpace
    hankel_singular_values: np.ndarray
    transform: np.ndarray
    inverse_transform: np.ndarray


def _gramian_factor(gramian: np.ndarray) -> np.ndarray:
    """A factor ``L`` with ``L L^T = gramian`` (Cholesky, or eigen-factor if semidefinite)."""
    symmetric = 0.5 * (gramian + gramian.T)
    try:
        return scipy.linalg.cholesky(symmetric, lower=True)
    except np.linalg.LinAlgError:
        values, vectors = scipy.linalg.eigh(symmetric)
        return vectors * np.sqrt(np.clip(values, 0.0, None))


def balanced_realization(plant: PlantLike, *, rtol: float = 1e-12) -> BalancedRealization:
    """Square-root balanced realization of a stable plant (scipy only, no slycot needed).

    The Gramians solve ``A W_c + W_c A^T + B B^T = 0`` and ``A^T W_o + W_o A + C^T C = 0``.
    With factors ``W_c = L_c L_c^T``, ``W_o = L_o L_o^T`` and the SVD
    ``L_o^T L_c = U S V^T``, the transformation is ``T = S^-1/2 U^T L_o^T`` and
    ``T^-1 = L_c V S^-1/2``; both Gramians of the result equal ``S``.

    Parameters
    ----------
    plant : plant
        A stable, minimal continuous-time plant (anything :func:`as_plant` accepts).
    rtol : float
        Hankel singular values below ``rtol`` times the largest mean a non-minimal plant.

    Raises
    ------
    UnsupportedPlantError
        If the plant is not asymptotically stable, or not minimal.
    ParameterError, NonFiniteError, MRFFTypeError
        If ``rtol`` is not a number in ``(0, 1)``.
    """
    original = as_plant(plant)
    rtol = relative_tolerance(rtol, "rtol")
    A, B, C, _ = plant_matrices(original)
    if np.max(np.linalg.eigvals(A).real) >= 0.0:
        raise UnsupportedPlantError(
            "plant is not asymptotically stable, so its Gramians do not exist; "
            "balanced_realization needs a stable plant"
        )
    controllability = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    observability = scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
    factor_c = _gramian_factor(controllability)
    factor_o = _gramian_factor(observability)
    U, singular_values, Vt = scipy.linalg.svd(factor_o.T @ factor_c)
    if singular_values[-1] <= rtol * singular_values[0]:
        raise UnsupportedPlantError(
            "plant is not minimal (a Hankel singular value is "
            f"{singular_values[-1]:.3g} against {singular_values[0]:.3g}); remove its "
            "uncontrollable or unobservable modes first (control.minreal)"
        )
    scale = 1.0 / np.sqrt(singular_values)
    transform = (scale[:, None] * U.T) @ factor_o.T
    inverse = (factor_c @ Vt.T) * scale[None, :]
    n = A.shape[0]
    import control

    balanced = control.ss(
        transform @ A @ inverse,
        transform @ B,
        C @ inverse,
        original.D,
        inputs=original.input_labels,
        outputs=original.output_labels,
        states=[f"xb[{i}]" for i in range(n)],
        name=original.name,
    )
    return BalancedRealization(
        plant=balanced,
        hankel_singular_values=read_only(singular_values),
        transform=read_only(transform),
        inverse_transform=read_only(inverse),
    )


def _square_zeros(A, B, C, D, rtol: float) -> np.ndarray:
    """Zeros of a square plant (already balanced by the caller).

    Strictly proper plants (``D = 0``, ``m <= n``) first have the infinite eigenvalues of
    the pencil deflated exactly by the orthogonal staircase of
    :func:`mrff.numerics.staircase.svd_core`; the zeros are then the eigenvalues of the zero
    dynamics ``J``. QZ on the whole pencil finds an infinite eigenvalue of index ``k`` only
    to ``eps^(1/k)``, which turns relative degree 3 or more into spurious huge finite
    zeros. Other plants go to QZ on the Rosenbrock pencil directly.
    """
    n = A.shape[0]
    if not np.any(D) and B.shape[1] <= n:
        from mrff.numerics.staircase import svd_core  # the staircase of the descriptor split

        try:
            core = svd_core(A, B, C, rtol=rtol, refuse_zero_at_origin=False)
        except UnsupportedPlantError as error:
            if "ambiguous" in str(error):  # the core failed its a-posteriori check
                raise
            raise UnsupportedPlantError(
                "the Rosenbrock pencil is singular: the plant's transfer matrix is not of "
                "full normal rank, so every complex number is a zero"
            ) from error
        return np.linalg.eigvals(core.J).astype(complex)
    pencil = np.block([[A, B], [C, D]])
    mass = np.zeros_like(pencil)
    mass[:n, :n] = np.eye(n)
    alpha, beta = scipy.linalg.eig(pencil, mass, right=False, homogeneous_eigvals=True)
    scale = np.linalg.norm(pencil, 1)
    # 0/0 generalized eigenvalues: the pencil is singular (not of full normal rank).
    if np.any((np.abs(beta) <= rtol) & (np.abs(alpha) <= rtol * scale)):
        raise UnsupportedPlantError(
            "the Rosenbrock pencil is singular: the plant's transfer matrix is not of full "
            "normal rank, so every complex number is a zero"
        )
    finite = np.abs(beta) * scale > rtol * np.abs(alpha)
    return alpha[finite] / beta[finite]


def invariant_zeros(plant: PlantLike, *, rtol: float = 1e-9) -> np.ndarray:
    """Invariant zeros of a plant: the values ``s`` where the Rosenbrock pencil
    ``[[A - s I, B], [C, D]]`` loses rank.

    Square strictly proper plants: the eigenvalues of the zero dynamics after the pencil's
    infinite eigenvalues are deflated by an orthogonal staircase (see ``_square_zeros``);
    other square plants: the finite generalized eigenvalues of the pencil (QZ). Non-square plants
    (e.g. over-actuated, ``m > p``) are squared down twice with random orthonormal
    projections of the longer side (of the user's plant; each square plant is then balanced
    by itself); the zeros of the plant are zeros of both squared-down plants, while the
    zeros a projection adds change with it. Candidates common to both are kept when the
    pencil drops below its normal rank ``n + min(m, p)`` there (the values where a
    full-row-rank ``m > p`` plant loses rank, as SLICOT AB08ND computes them).

    Parameters
    ----------
    plant : plant
        Anything :func:`as_plant` accepts.
    rtol : float
        Relative tolerance of the rank decisions: a singular value below ``rtol`` times
        the largest counts as zero in the staircase, and a generalized eigenvalue larger
        than ``||pencil|| / rtol`` is taken as infinite by QZ.

    Returns
    -------
    ndarray of complex
        The zeros, sorted by real part then imaginary part.

    Raises
    ------
    UnsupportedPlantError
        If the transfer matrix is not of full normal rank (every ``s`` would be a zero).
    ParameterError, NonFiniteError, MRFFTypeError
        If ``rtol`` is not a number in ``(0, 1)``.

    Notes
    -----
    The decisions are taken on the plant balanced by powers of two
    (:func:`mrff.numerics.staircase.balance`), whose zeros are the same.
    """
    A, B, C, D = plant_matrices(plant)
    rtol = relative_tolerance(rtol, "rtol")
    from mrff.numerics.staircase import balance  # the balancing lives with the structural decisions

    # zeros do not change under the diagonal scalings of the balancing, and every rank
    # decision below is then independent of the units of states, inputs and outputs
    m = B.shape[1]
    p = C.shape[0]
    if p == m and not np.any(D) and m <= A.shape[0]:
        # the staircase balances by itself, and it checks its result against the user's
        # plant (a round-off entry can poison the balancing; it retries without it)
        return _sorted_zeros(_square_zeros(A, B, C, D, rtol))
    user = (A, B, C, D)
    balanced = balance(A, B, C)
    A, B, C, D = balanced.A, balanced.B, balanced.C, balanced.scale_D(D)
    if p == m:
        zeros = _square_zeros(A, B, C, D, rtol)
    else:
        zeros = _nonsquare_zeros(A, B, C, D, rtol, candidates_from=user)
    return _sorted_zeros(zeros)


def _sorted_zeros(zeros: np.ndarray) -> np.ndarray:
    return zeros[np.lexsort((zeros.imag, zeros.real))]


def _nonsquare_zeros(A, B, C, D, rtol, candidates_from=None):
    """Zeros of a non-square plant: candidates from two random square-downs of the plant
    ``candidates_from`` (default: ``(A, B, C, D)``; squared down unbalanced, since a
    projection of the balanced plant mixes columns of very different sizes, and
    :func:`_square_zeros` balances the square plant itself), kept where the pencil of the
    balanced ``(A, B, C, D)`` drops below its normal rank ``n + min(m, p)``."""
    n, m = B.shape
    p = C.shape[0]
    A0, B0, C0, D0 = (A, B, C, D) if candidates_from is None else candidates_from
    generator = np.random.default_rng(20240607)
    candidates = []
    for _ in range(2):
        if p > m:
            projection, _ = np.linalg.qr(generator.standard_normal((p, m)))
            square = (A0, B0, projection.T @ C0, projection.T @ D0)
        else:
            projection, _ = np.linalg.qr(generator.standard_normal((m, p)))
            square = (A0, B0 @ projection, C0, D0 @ projection)
        if not np.any(square[3]) and min(m, p) <= n:
            candidates.append(invariant_zeros(square, rtol=rtol))
        else:
            candidates.append(_square_zeros(*square, rtol))
    pencil_norm = np.linalg.norm(np.block([[A, B], [C, D]]), 2)
    normal_rank = n + min(m, p)
    kept = []
    for z in candidates[0]:
        if candidates[1].size == 0:
            break
        closest = np.min(np.abs(candidates[1] - z))
        if closest > 1e-6 * max(1.0, abs(z)):
            continue
        pencil = np.block([[A - z * np.eye(n), B], [C, D]])
        singular_values = np.linalg.svd(pencil, compute_uv=False)
        if singular_values[normal_rank - 1] <= 1e-8 * (pencil_norm + abs(z)):
            kept.append(z)
    return np.array(kept, dtype=complex)
