"""A small QP adapter for real-time MPC: DAQP with warm start and row scaling, quadprog as fallback.

Problem form (H fixed for the solver's life, as in linear MPC; the linear term and bounds change
every tick)::

    minimise   1/2 x^T H x + g^T x
    subject to var_lower <= x <= var_upper          (simple bounds, optional)
               row_lower <= R x <= row_upper        (general rows, fixed R)

Why row scaling: MPC rows that map accelerations to predicted widths have norms ~dt^2 (1e-3 here);
active-set tolerances are absolute, so unscaled rows are enforced ~1e3 times looser than others and
solutions lose digits. Every general row is divided by its Euclidean norm once (the bounds are
scaled by the same factor every solve), which changes no solution.

Warm start: :class:`QPSolver` keeps one DAQP workspace and only updates the linear term and the
bounds, so DAQP starts each solve from the previous tick's working set. After a failure (and on
:meth:`QPSolver.reset`) the workspace is set up afresh (cold start).

How DAQP is called (``backend``): DAQP's Python ``Model`` wraps two C calls per solve
(``daqp_update_ldp`` and ``daqp_solve``) in ~3 us of Python work (keyword parsing, buffer checks,
a result dict and array copies), about as long as the C solve itself on these 15-variable QPs.
``backend="c"`` calls those same two C functions of the installed extension directly through
:mod:`ctypes`, on preallocated buffers the caller fills in place (``linear_buffer`` etc.). It is
used only for the daqp release whose struct layouts it was written against (:data:`DAQP_C_VERSION`,
read from that wheel's debug information), and only after a self-check at construction (workspace
sizes, every default setting compared with ``daqp.Model().settings``, one solve compared with
``daqp.Model``); otherwise ``"auto"`` falls back to the ``Model`` path (``backend="model"``). Both
run the identical C algorithm on identical data: tests check they agree bit for bit.

Also here: :func:`condense_linear_mpc`, the generic condensing of a linear state-space MPC into this
QP form (used by the model-based MPC baseline).

Symbol table (MPC condensing): x_k state (nx,), u_k input (nu,), y_k = C x_k output (ny,),
A, B, C model matrices -> ``a``, ``b``, ``c``; Q_y output weight, R_u input weight, P terminal factor
-> ``q_y``, ``r_u``, ``terminal_factor``; N horizon; U = [u_0; ...; u_{N-1}] the decision vector;
X = Phi x_0 + Gamma U the stacked prediction x_{1..N}.
"""

from __future__ import annotations

import ctypes
import functools
import importlib.metadata
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
import quadprog
from numpy.typing import NDArray

from letac.errors import InputError

__all__ = [
    "DAQP_C_VERSION",
    "INFINITY",
    "CondensedMPC",
    "QPResult",
    "QPSolver",
    "QPStatus",
    "condense_linear_mpc",
    "daqp_c_available",
    "solve_box_qp",
]

FloatArray = NDArray[np.float64]
QPStatus = Literal["optimal", "infeasible", "iteration_limit", "failed"]
SolverName = Literal["daqp", "quadprog"]
Backend = Literal["auto", "c", "model"]

#: Bounds beyond this magnitude are "no bound" (DAQP's own infinity is 1e30).
INFINITY = 1e30

#: The daqp release whose C struct layouts :class:`_DaqpC` mirrors (other versions use ``Model``).
DAQP_C_VERSION = "0.11.0"

_DAQP_STATUS: dict[int, QPStatus] = {1: "optimal", 2: "optimal", -1: "infeasible", -4: "iteration_limit"}

# DAQP's update mask bits (daqp_update_ldp): 4 = linear term (v), 8 = bounds (d).
_UPDATE_LINEAR_AND_BOUNDS = 4 | 8


class _Problem(ctypes.Structure):
    """DAQPProblem of daqp 0.11.0 (80 bytes): sizes and pointers to the caller's arrays."""

    _fields_ = [
        ("n", ctypes.c_int),
        ("m", ctypes.c_int),
        ("ms", ctypes.c_int),
        ("H", ctypes.c_void_p),
        ("f", ctypes.c_void_p),
        ("A", ctypes.c_void_p),
        ("bupper", ctypes.c_void_p),
        ("blower", ctypes.c_void_p),
        ("sense", ctypes.c_void_p),
        ("break_points", ctypes.c_void_p),
        ("nh", ctypes.c_int),
        ("problem_type", ctypes.c_int),
    ]


class _Result(ctypes.Structure):
    """DAQPResult of daqp 0.11.0 (64 bytes): DAQP writes x and lam into the arrays pointed to."""

    _fields_ = [
        ("x", ctypes.c_void_p),
        ("lam", ctypes.c_void_p),
        ("fval", ctypes.c_double),
        ("soft_slack", ctypes.c_double),
        ("exitflag", ctypes.c_int),
        ("iter", ctypes.c_int),
        ("nodes", ctypes.c_int),
        ("solve_time", ctypes.c_double),
        ("setup_time", ctypes.c_double),
    ]


class _Settings(ctypes.Structure):
    """DAQPSettings of daqp 0.11.0 (136 bytes); field names as in ``daqp.Model().settings``."""

    _fields_ = [
        ("primal_tol", ctypes.c_double),
        ("dual_tol", ctypes.c_double),
        ("zero_tol", ctypes.c_double),
        ("pivot_tol", ctypes.c_double),
        ("progress_tol", ctypes.c_double),
        ("cycle_tol", ctypes.c_int),
        ("iter_limit", ctypes.c_int),
        ("fval_bound", ctypes.c_double),
        ("eps_prox", ctypes.c_double),
        ("eta_prox", ctypes.c_double),
        ("rho_soft", ctypes.c_double),
        ("rel_subopt", ctypes.c_double),
        ("abs_subopt", ctypes.c_double),
        ("sing_tol", ctypes.c_double),
        ("refactor_tol", ctypes.c_double),
        ("time_limit", ctypes.c_double),
        ("w_soft", ctypes.c_double),
        ("eq_reduction", ctypes.c_int),
        ("presolve", ctypes.c_int),
    ]


# DAQPWorkspace of daqp 0.11.0 is 328 bytes; the fields read here, by byte offset.
_WORKSPACE_BYTES = 328
_WS_N, _WS_M, _WS_MS, _WS_SETTINGS = 8, 12, 16, 224

_SIZES_OK = ctypes.sizeof(_Problem) == 80 and ctypes.sizeof(_Result) == 64 and ctypes.sizeof(_Settings) == 136


@functools.cache
def _daqp_c_library() -> Any:
    """The daqp extension module opened as a C library (ctypes.CDLL), or None when the installed
    daqp is not :data:`DAQP_C_VERSION`, lacks a symbol, or the structs do not have the sizes of
    that release on this platform."""
    try:
        if importlib.metadata.version("daqp") != DAQP_C_VERSION or not _SIZES_OK:
            return None
        import daqp

        lib = ctypes.CDLL(daqp.__file__)
        for name in ("setup_daqp", "daqp_update_ldp", "daqp_solve", "free_daqp_workspace", "free_daqp_ldp"):
            getattr(lib, name)
    except (ImportError, OSError, AttributeError, importlib.metadata.PackageNotFoundError):
        return None
    # No argtypes: every argument is passed as a ctypes object (byref / c_int), the cheapest call.
    lib.setup_daqp.restype = ctypes.c_int
    lib.daqp_update_ldp.restype = ctypes.c_int
    lib.daqp_solve.restype = None
    lib.free_daqp_workspace.restype = None
    lib.free_daqp_ldp.restype = None
    return lib


def daqp_c_available() -> bool:
    """Whether the direct C path (``QPSolver(backend="c")``) can be used with the installed daqp."""
    return _daqp_c_library() is not None


def _free_workspace(lib: Any, work: Any, state: list[bool]) -> None:
    """Release DAQP's own allocations inside ``work`` (once; a finalizer and reset both call it)."""
    if state[0]:
        lib.free_daqp_workspace(ctypes.byref(work))
        lib.free_daqp_ldp(ctypes.byref(work))
        state[0] = False


class _DaqpC:
    """One DAQP workspace driven through the C API (daqp 0.11.0): setup once, then per solve
    ``daqp_update_ldp`` (linear term and bounds) + ``daqp_solve``, DAQP's own warm start.

    The problem struct points at arrays owned here (``hessian``, ``rows``, ``linear``, ``upper``,
    ``lower``); callers write ``linear``/``upper``/``lower`` in place before :meth:`solve`. DAQP
    writes the minimiser into ``x``. Raises RuntimeError when setup or the layout self-check fails
    (:class:`QPSolver` then uses ``daqp.Model``).
    """

    def __init__(
        self,
        lib: Any,
        hessian: FloatArray,
        rows: FloatArray,
        n_simple: int,
        linear: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        settings: dict[str, float],
    ) -> None:
        n = hessian.shape[0]
        m = lower.shape[0]
        self._lib = lib
        self.hessian = hessian
        self.rows = rows
        self.linear, self.lower, self.upper = linear, lower, upper
        self.x = np.zeros(n)
        self._lam = np.zeros(max(m, 1))
        self._sense = np.zeros(max(m, 1), dtype=np.intc)
        self._settings = settings
        has_bounds, has_rows = m > 0, rows.shape[0] > 0  # NULL pointers for empty parts, as daqp does
        self._problem = _Problem(
            n,
            m,
            n_simple,
            hessian.ctypes.data,
            linear.ctypes.data,
            rows.ctypes.data if has_rows else None,
            upper.ctypes.data if has_bounds else None,
            lower.ctypes.data if has_bounds else None,
            self._sense.ctypes.data if has_bounds else None,
            None,
            0,
            0,
        )
        self.result = _Result(self.x.ctypes.data, self._lam.ctypes.data if has_bounds else None)
        self._work = (ctypes.c_double * (_WORKSPACE_BYTES // 8))()  # zeroed, 8-byte aligned
        self._live = [False]
        self._finalizer = weakref.finalize(self, _free_workspace, lib, self._work, self._live)
        # prebuilt call arguments (the per-solve path allocates nothing)
        self._update = lib.daqp_update_ldp
        self._solve = lib.daqp_solve
        self._mask = ctypes.c_int(_UPDATE_LINEAR_AND_BOUNDS)
        self._work_ref = ctypes.byref(self._work)
        self._problem_ref = ctypes.byref(self._problem)
        self._result_ref = ctypes.byref(self.result)
        self.setup()

    def setup(self) -> None:
        """(Re)build the workspace: a cold start. Set up on neutral data (g = 0, no bounds), so a
        tick with inconsistent bounds cannot make the setup itself fail; :meth:`solve` then
        loads the buffers as on every tick."""
        _free_workspace(self._lib, self._work, self._live)
        ctypes.memset(self._work, 0, _WORKSPACE_BYTES)
        self._sense[:] = 0
        saved = (self.linear.copy(), self.lower.copy(), self.upper.copy())
        self.linear[:] = 0.0
        self.lower[:] = -INFINITY
        self.upper[:] = INFINITY
        try:
            flag = self._lib.setup_daqp(self._problem_ref, self._work_ref, None)
        finally:
            self.linear[:], self.lower[:], self.upper[:] = saved
        if flag < 0:
            raise RuntimeError(f"setup_daqp exit flag {flag}")
        self._live[0] = True
        base = ctypes.addressof(self._work)
        sizes = [ctypes.c_int.from_address(base + off).value for off in (_WS_N, _WS_M, _WS_MS)]
        if sizes != [self._problem.n, self._problem.m, self._problem.ms]:
            raise RuntimeError(f"workspace sizes {sizes} do not match the problem: layout differs")
        address = ctypes.c_void_p.from_address(base + _WS_SETTINGS).value
        if not address:
            raise RuntimeError("DAQP allocated no settings: layout differs")
        settings = _Settings.from_address(address)
        for name, value in self._settings.items():
            setattr(settings, name, value)

    def settings(self) -> dict[str, float]:
        """The workspace's current settings (for the layout self-check and tests)."""
        address = ctypes.c_void_p.from_address(ctypes.addressof(self._work) + _WS_SETTINGS).value
        if not address:
            raise RuntimeError("the DAQP workspace has no settings")
        settings = _Settings.from_address(address)
        return {field[0]: getattr(settings, field[0]) for field in _Settings._fields_}

    def prebound(self) -> tuple[Any, ...]:
        """(update, mask, work, problem, solve, result ref, result, x): what one warm-started solve
        needs, for :meth:`QPSolver.solve_buffers` to call without attribute lookups. Valid for
        this object's life (:meth:`setup` reuses the same memory)."""
        return (
            self._update,
            self._mask,
            self._work_ref,
            self._problem_ref,
            self._solve,
            self._result_ref,
            self.result,
            self.x,
        )

    def solve(self) -> int:
        """Update the linear term and bounds from the buffers and solve; DAQP's exit flag (the
        iterations and objective are then in :attr:`result`, the minimiser in :attr:`x`)."""
        flag: int = self._update(self._mask, self._work_ref, self._problem_ref)
        if flag < 0:
            return flag
        self._solve(self._result_ref, self._work_ref)
        exitflag: int = self.result.exitflag
        return exitflag


class QPResult(NamedTuple):
    """Solution of one QP (a named tuple: immutable and ~4x cheaper to create than a frozen
    dataclass, which matters at a few microseconds per solve).

    ``x`` is the minimiser (NaN-filled when ``status`` is not ``"optimal"``); ``solver`` says which
    solver produced it (``"quadprog"`` after a DAQP failure); ``solve_us`` is the wall time of the
    solver call(s) in microseconds; ``iterations`` the active-set iterations (DAQP) or -1.
    """

    x: FloatArray
    status: QPStatus
    solver: SolverName
    solve_us: float
    iterations: int
    objective: float


def _new_result(
    x: FloatArray, status: QPStatus, solver: SolverName, solve_us: float, iterations: int, objective: float
) -> QPResult:
    """QPResult(...) without the named tuple's Python-level ``__new__`` (~0.15 us of the ~3 us hot
    solve): the tuple is built directly, fields in declaration order."""
    return tuple.__new__(QPResult, (x, status, solver, solve_us, iterations, objective))


class QPSolver:
    """Repeated solves of a QP with fixed H and R (DAQP, warm-started, rows scaled to unit norm).

    Args:
        hessian: (n, n) symmetric positive definite.
        rows: (m, n) general constraint rows R (m may be 0).
        simple_bounds: whether ``var_lower``/``var_upper`` are passed to :meth:`solve`.
        scale_rows: divide each row of R by its norm (recommended; see module docstring).
        warm_start: keep DAQP's working set between solves (False: cold start every solve).
        fallback: on a DAQP failure, retry with quadprog before reporting failure.
        primal_tol: DAQP's primal feasibility tolerance on the (scaled) rows.
        iter_limit: DAQP's iteration limit (None: DAQP's default).
        backend: ``"c"`` DAQP's C functions through ctypes (raises InputError when unavailable),
            ``"model"`` the ``daqp.Model`` Python API, ``"auto"`` the C path when
            :func:`daqp_c_available` and its self-check pass, else ``"model"``. The chosen one is
            in :attr:`backend`.
        timer: nanosecond clock for ``solve_us`` (injectable for tests).

    Solver-side data lives in three buffers, ``linear_buffer`` (n,), ``lower_buffer`` and
    ``upper_buffer`` (n_simple + m,: simple bounds first, then the rows already multiplied by
    :attr:`row_scale`). :meth:`solve`, :meth:`solve_prepared` and :meth:`solve_quadprog` overwrite
    them; real-time callers may fill them in place and call :meth:`solve_buffers`.
    """

    def __init__(
        self,
        hessian: FloatArray,
        rows: FloatArray,
        *,
        simple_bounds: bool = True,
        scale_rows: bool = True,
        warm_start: bool = True,
        fallback: bool = True,
        primal_tol: float = 1e-9,
        iter_limit: int | None = None,
        backend: Backend = "auto",
        timer: Callable[[], int] = time.perf_counter_ns,
    ) -> None:
        import daqp  # the C solver; imported here so importing this module stays cheap

        h = np.ascontiguousarray(hessian, dtype=np.float64)
        r = np.ascontiguousarray(rows, dtype=np.float64).reshape(-1, h.shape[0])
        n = h.shape[0]
        if h.shape != (n, n) or not np.all(np.isfinite(h)) or not np.all(np.isfinite(r)):
            raise InputError(f"QPSolver needs a finite square hessian and rows with {n} columns")
        norms = np.linalg.norm(r, axis=1)
        if np.any(norms == 0.0):
            raise InputError("QPSolver: a constraint row is all zeros; drop it before building the solver")
        if backend not in ("auto", "c", "model"):
            raise InputError(f"QPSolver backend must be 'auto', 'c' or 'model', got {backend!r}")
        self.n_vars = n
        self.n_rows = r.shape[0]
        self.simple_bounds = simple_bounds
        self._row_scale = 1.0 / norms if scale_rows else np.ones_like(norms)
        self._rows_scaled = np.ascontiguousarray(r * self._row_scale[:, None])
        self._hessian = h
        self._warm_start = warm_start
        self._fallback = fallback
        self._timer = timer
        n_simple = n if simple_bounds else 0
        self._n_simple = n_simple
        self._upper = np.full(n_simple + self.n_rows, INFINITY)
        self._lower = np.full(n_simple + self.n_rows, -INFINITY)
        self._linear = np.zeros(n)
        self._daqp = daqp
        self._settings: dict[str, float] = {"primal_tol": primal_tol}
        if iter_limit is not None:
            self._settings["iter_limit"] = int(iter_limit)
        self._c: _DaqpC | None = None
        if backend != "model":
            self._c = self._new_c_solver()
            if self._c is None and backend == "c":
                raise InputError(
                    f"QPSolver backend 'c' needs daqp {DAQP_C_VERSION} (its C layout self-check failed or "
                    "another version is installed); use backend='auto'"
                )
        self.backend: Literal["c", "model"] = "c" if self._c is not None else "model"
        self._c_hot = self._c.prebound() if self._c is not None and warm_start else None
        self._model: Any = self._new_model() if self._c is None else None
        # quadprog form: C^T x >= b with C = [I, -I, R_s^T, -R_s^T] (simple parts only if used).
        blocks = ([np.eye(n), -np.eye(n)] if simple_bounds else []) + [
            self._rows_scaled.T,
            -self._rows_scaled.T,
        ]
        self._qp_constraints = np.ascontiguousarray(np.hstack(blocks)) if blocks else np.zeros((n, 0))
        self.last_status: QPStatus = "optimal"

    def _new_model(self, *, default_settings: bool = False) -> Any:
        """A daqp.Model set up on neutral data (g = 0, no bounds; like :meth:`_DaqpC.setup`): every
        solve then loads the buffers with ``update``. Our settings unless ``default_settings``."""
        model = self._daqp.Model()
        exitflag, _ = model.setup(
            self._hessian,
            np.zeros(self.n_vars),
            self._rows_scaled,
            np.full(self._upper.size, INFINITY),
            np.full(self._lower.size, -INFINITY),
        )
        if exitflag < 0:
            raise InputError(
                f"DAQP refused the QP (setup exit flag {exitflag}); check that H is positive definite"
            )
        if not default_settings:
            model.settings = self._settings
        return model

    def _new_c_solver(self) -> _DaqpC | None:
        """The direct C path, if the library is the expected release and passes the self-check:
        every default setting equals daqp.Model's, and an unconstrained probe solve equals the
        Model's answer exactly. None otherwise (the Model path is used)."""
        lib = _daqp_c_library()
        if lib is None:
            return None
        try:
            c_solver = _DaqpC(
                lib,
                self._hessian,
                self._rows_scaled,
                self._n_simple,
                self._linear,
                self._lower,
                self._upper,
                {},
            )
            defaults = self._daqp.Model().settings
            ours = c_solver.settings()
            if set(defaults) != set(ours) or any(ours[k] != defaults[k] for k in defaults):
                return None
            # probe: both set up with g = 0, then updated to g = ones (no bounds) and solved: the
            # same C calls on the same data, so the minimisers must be identical
            model = self._new_model(default_settings=True)
            self._linear[:] = 1.0
            flag = c_solver.solve()
            self._model_update(model)
            x_model, _, flag_model, _ = model.solve()
            ok = flag == flag_model == 1 and np.array_equal(c_solver.x, x_model)
            self._linear[:] = 0.0
            if not ok:
                return None
            c_solver._settings = self._settings
            c_solver.setup()
        except (RuntimeError, ValueError, InputError):
            return None
        return c_solver

    def _model_update(self, model: Any) -> int:
        """daqp.Model.update from the buffers (the linear term alone when there are no bounds:
        daqp's wrapper cannot take empty bound arrays)."""
        if self._lower.size:
            flag: int = model.update(f=self._linear, bupper=self._upper, blower=self._lower)
        else:
            flag = model.update(f=self._linear)
        return flag

    def reset(self) -> None:
        """Forget the working set (the next solve is a cold start, as after construction)."""
        if self._c is not None:
            self._c.setup()
        else:
            self._model = self._new_model()

    @property
    def linear_buffer(self) -> FloatArray:
        """The solver's linear term g (n,), to fill in place before :meth:`solve_buffers`."""
        return self._linear

    @property
    def lower_buffer(self) -> FloatArray:
        """Solver-side lower bounds (simple bounds, then rows times :attr:`row_scale`), in place."""
        return self._lower

    @property
    def upper_buffer(self) -> FloatArray:
        """Solver-side upper bounds (simple bounds, then rows times :attr:`row_scale`), in place."""
        return self._upper

    def solve(
        self,
        linear: FloatArray,
        row_lower: FloatArray,
        row_upper: FloatArray,
        var_lower: FloatArray | None = None,
        var_upper: FloatArray | None = None,
    ) -> QPResult:
        """Solve with linear term ``linear`` (n,) and bounds (unscaled; +-inf or |b| >= 1e30: none);
        :meth:`load` + :meth:`solve_buffers`, ``solve_us`` covering both."""
        start = self._timer()
        self.load(linear, row_lower, row_upper, var_lower, var_upper)
        return self._solve_buffers(start)

    def load(
        self,
        linear: FloatArray,
        row_lower: FloatArray,
        row_upper: FloatArray,
        var_lower: FloatArray | None = None,
        var_upper: FloatArray | None = None,
    ) -> None:
        """Write one tick's data into the solver's buffers (rows scaled) without solving."""
        self._fill_bounds(self._lower, self._upper, row_lower, row_upper, var_lower, var_upper)
        self._linear[:] = linear

    @property
    def row_scale(self) -> FloatArray:
        """The factor each general row (and its bounds) is multiplied by (1 / row norm, or 1)."""
        return self._row_scale

    def prepare_bounds(
        self,
        row_lower: FloatArray,
        row_upper: FloatArray,
        var_lower: FloatArray | None = None,
        var_upper: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Full solver-side bounds (simple bounds first, then the scaled rows), new arrays, for
        :meth:`solve_prepared` (callers that build bounds every tick can build these directly)."""
        lower = np.empty(self._n_simple + self.n_rows)
        upper = np.empty(self._n_simple + self.n_rows)
        self._fill_bounds(lower, upper, row_lower, row_upper, var_lower, var_upper)
        return lower, upper

    def _fill_bounds(
        self,
        lower: FloatArray,
        upper: FloatArray,
        row_lower: FloatArray,
        row_upper: FloatArray,
        var_lower: FloatArray | None,
        var_upper: FloatArray | None,
    ) -> None:
        """Write solver-side bounds in place: simple bounds first, then the rows scaled to unit norm."""
        n_s = self._n_simple
        if n_s:
            if var_lower is None or var_upper is None:
                raise InputError("QPSolver was built with simple_bounds=True; pass var_lower and var_upper")
            lower[:n_s] = var_lower
            upper[:n_s] = var_upper
        np.multiply(row_lower, self._row_scale, out=lower[n_s:])
        np.multiply(row_upper, self._row_scale, out=upper[n_s:])

    def solve_prepared(self, linear: FloatArray, lower: FloatArray, upper: FloatArray) -> QPResult:
        """Solve with bounds already in solver form (:meth:`prepare_bounds`): the data copied into
        the solver's buffers (skipped for the buffers themselves), then :meth:`solve_buffers`;
        ``solve_us`` covers the copy and the solve."""
        start = self._timer()
        if linear is not self._linear:
            self._linear[:] = linear
        if lower is not self._lower:
            self._lower[:] = lower
        if upper is not self._upper:
            self._upper[:] = upper
        return self._solve_buffers(start)

    def solve_buffers(self) -> QPResult:
        """Solve with the data now in ``linear_buffer``, ``lower_buffer``, ``upper_buffer``:
        DAQP's warm-started update + solve, the quadprog fallback on failure."""
        return self._solve_buffers(self._timer())

    def _solve_buffers(self, start: int) -> QPResult:
        hot = self._c_hot
        if hot is not None:  # the per-tick path: two C calls, everything prebound (~1 us of Python)
            update, mask, work, problem, solve, result_ref, result, x_buffer = hot
            exitflag = update(mask, work, problem)
            if exitflag >= 0:
                solve(result_ref, work)
                exitflag = result.exitflag
                if exitflag == 1 or exitflag == 2:  # optimal (2: soft optimal); x is finite then
                    x = x_buffer.copy()
                    elapsed_ns = self._timer() - start
                    self.last_status = "optimal"
                    return _new_result(x, "optimal", "daqp", elapsed_ns * 1e-3, result.iter, result.fval)
        elif self._c is not None:  # C path, cold start every solve
            self._c.setup()
            exitflag = self._c.solve()
            if exitflag == 1 or exitflag == 2:
                x = self._c.x.copy()
                elapsed_ns = self._timer() - start
                self.last_status = "optimal"
                return _new_result(
                    x, "optimal", "daqp", elapsed_ns * 1e-3, self._c.result.iter, self._c.result.fval
                )
        else:
            if not self._warm_start:
                self._model = self._new_model()
            # update refuses inconsistent bounds (lower > upper) with a negative flag and keeps the
            # previous data: that tick has failed (solving on would answer the previous tick's QP)
            exitflag = self._model_update(self._model)
            if exitflag >= 0:
                x, objective, exitflag, info = self._model.solve()
            if exitflag == 1 or exitflag == 2:
                elapsed_ns = self._timer() - start
                self.last_status = "optimal"
                return QPResult(x, "optimal", "daqp", elapsed_ns * 1e-3, info["iterations"], objective)
        elapsed_ns = self._timer() - start
        status = _DAQP_STATUS.get(int(exitflag), "failed")
        # DAQP failed: cold-start DAQP next time and try quadprog now.
        self.reset()
        if self._fallback:
            start = self._timer()
            result = self._solve_quadprog()
            elapsed_ns += self._timer() - start
            if result is not None:
                self.last_status = "optimal"
                return QPResult(result[0], "optimal", "quadprog", elapsed_ns * 1e-3, -1, result[1])
        self.last_status = status if status != "optimal" else "failed"
        return QPResult(np.full(self.n_vars, np.nan), self.last_status, "daqp", elapsed_ns * 1e-3, -1, np.nan)

    def solve_quadprog(
        self,
        linear: FloatArray,
        row_lower: FloatArray,
        row_upper: FloatArray,
        var_lower: FloatArray | None = None,
        var_upper: FloatArray | None = None,
    ) -> QPResult:
        """The same problem solved by quadprog only (the cross-check; scaled rows as well)."""
        self.load(linear, row_lower, row_upper, var_lower, var_upper)
        start = self._timer()
        result = self._solve_quadprog()
        elapsed_us = (self._timer() - start) * 1e-3
        if result is None:
            return QPResult(np.full(self.n_vars, np.nan), "infeasible", "quadprog", elapsed_us, -1, np.nan)
        return QPResult(result[0], "optimal", "quadprog", elapsed_us, -1, result[1])

    def _solve_quadprog(self) -> tuple[FloatArray, float] | None:
        n_s = self._n_simple
        lower, upper = self._lower, self._upper
        bounds = np.concatenate([lower[:n_s], -upper[:n_s], lower[n_s:], -upper[n_s:]])
        keep = bounds > -0.5 * INFINITY  # drop absent bounds (quadprog has no infinity)
        try:
            x, objective, *_ = quadprog.solve_qp(
                self._hessian, -self._linear, self._qp_constraints[:, keep], bounds[keep], 0
            )
        except ValueError:  # "constraints are inconsistent, no solution"
            return None
        return np.asarray(x, dtype=np.float64), float(objective)


def solve_box_qp(
    hessian: FloatArray,
    linear: FloatArray,
    rows: FloatArray,
    row_lower: FloatArray,
    row_upper: FloatArray,
    var_lower: FloatArray | None = None,
    var_upper: FloatArray | None = None,
    *,
    solver: SolverName = "daqp",
) -> QPResult:
    """One-off solve of min 1/2 x^T H x + g^T x s.t. row/variable bounds (see :class:`QPSolver`)."""
    qp = QPSolver(hessian, rows, simple_bounds=var_lower is not None or var_upper is not None)
    n = qp.n_vars
    v_lo = None if not qp.simple_bounds else (np.full(n, -np.inf) if var_lower is None else var_lower)
    v_hi = None if not qp.simple_bounds else (np.full(n, np.inf) if var_upper is None else var_upper)
    if solver == "quadprog":
        return qp.solve_quadprog(linear, row_lower, row_upper, v_lo, v_hi)
    return qp.solve(linear, row_lower, row_upper, v_lo, v_hi)


@dataclass(frozen=True, eq=False)
class CondensedMPC:
    """A linear MPC condensed into the QP of :class:`QPSolver` (decision U = [u_0; ...; u_{N-1}]).

    Cost: sum_{k=1}^{N} w_k (C x_k - r_k)^T Q_y (C x_k - r_k) + sum_{k=0}^{N-1} u_k^T R_u u_k,
    w = (1, ..., 1, P). ``hessian`` (N nu, N nu); :meth:`linear_term` gives g for a state x_0 and a
    reference; :meth:`row_bounds` the bounds of ``rows`` (one row per finite state bound and step);
    ``input_lower``/``input_upper`` (N nu,) are the simple bounds on U.
    """

    horizon: int
    n_states: int
    n_inputs: int
    n_outputs: int
    hessian: FloatArray
    state_map: FloatArray  # Phi (N nx, nx)
    input_map: FloatArray  # Gamma (N nx, N nu)
    linear_from_state: FloatArray  # (N nu, nx): g = linear_from_state x0 - linear_from_reference r
    linear_from_reference: FloatArray  # (N nu, N ny)
    rows: FloatArray  # (m, N nu)
    rows_from_state: FloatArray  # (m, nx)
    row_lower_base: FloatArray  # (m,)
    row_upper_base: FloatArray  # (m,)
    input_lower: FloatArray  # (N nu,)
    input_upper: FloatArray  # (N nu,)

    def linear_term(self, state: FloatArray, reference: FloatArray) -> FloatArray:
        """g (N nu,) for the current state x_0 (nx,) and output reference (ny,) or (N, ny)."""
        ref = np.broadcast_to(np.asarray(reference, dtype=np.float64), (self.horizon, self.n_outputs))
        return np.asarray(self.linear_from_state @ state - self.linear_from_reference @ ref.reshape(-1))

    def row_bounds(self, state: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Lower and upper bounds (m,) of ``rows`` U for the current state x_0."""
        shift = self.rows_from_state @ state
        return self.row_lower_base - shift, self.row_upper_base - shift

    def predict(self, state: FloatArray, inputs: FloatArray) -> FloatArray:
        """Predicted states x_{1..N} (N, nx) for U (N nu,) or (N, nu)."""
        u = np.asarray(inputs, dtype=np.float64).reshape(-1)
        return np.asarray(self.state_map @ state + self.input_map @ u).reshape(self.horizon, self.n_states)

    def solver(self, **options: object) -> QPSolver:
        """A :class:`QPSolver` for this problem (input bounds as simple bounds); options pass through."""
        rows = self.rows if self.rows.size else np.zeros((0, self.hessian.shape[0]))
        return QPSolver(self.hessian, rows, simple_bounds=True, **options)  # type: ignore[arg-type]


def condense_linear_mpc(
    a: FloatArray,
    b: FloatArray,
    c: FloatArray,
    q_y: FloatArray,
    r_u: FloatArray,
    horizon: int,
    *,
    terminal_factor: float = 1.0,
    input_lower: FloatArray | float = -np.inf,
    input_upper: FloatArray | float = np.inf,
    state_lower: FloatArray | None = None,
    state_upper: FloatArray | None = None,
) -> CondensedMPC:
    """Condense x_{k+1} = A x_k + B u_k, y = C x into the QP over U (see :class:`CondensedMPC`).

    ``q_y`` (ny, ny) and ``r_u`` (nu, nu) symmetric (R_u positive definite so H is); bounds on u
    broadcast to (nu,); ``state_lower``/``state_upper`` (nx,) with +-inf for free components: each
    component with a finite bound on either side gives N rows (steps 1..N), in step-major order.
    """
    a_m = np.atleast_2d(np.asarray(a, dtype=np.float64))
    nx = a_m.shape[0]
    b_m = np.asarray(b, dtype=np.float64).reshape(nx, -1)
    nu = b_m.shape[1]
    c_m = np.asarray(c, dtype=np.float64).reshape(-1, nx)
    ny = c_m.shape[0]
    q = np.asarray(q_y, dtype=np.float64).reshape(ny, ny)
    r = np.asarray(r_u, dtype=np.float64).reshape(nu, nu)
    n = int(horizon)
    if a_m.shape != (nx, nx) or n < 1 or not terminal_factor > 0:
        raise InputError("condense_linear_mpc: A must be square, horizon >= 1 and terminal_factor > 0")
    phi = np.zeros((n * nx, nx))
    gamma = np.zeros((n * nx, n * nu))
    power = np.eye(nx)
    powers = []
    for k in range(n):
        powers.append(power)  # A^k
        power = a_m @ power
        phi[k * nx : (k + 1) * nx] = power  # A^{k+1}
    for k in range(n):
        for j in range(k + 1):
            gamma[k * nx : (k + 1) * nx, j * nu : (j + 1) * nu] = powers[k - j] @ b_m
    c_bar = np.kron(np.eye(n), c_m)
    weights = np.ones(n)
    weights[-1] = terminal_factor
    q_bar = np.kron(np.diag(weights), q)
    r_bar = np.kron(np.eye(n), r)
    cg = c_bar @ gamma
    hessian = 2.0 * (cg.T @ q_bar @ cg + r_bar)
    hessian = 0.5 * (hessian + hessian.T)
    lin_state = 2.0 * cg.T @ q_bar @ c_bar @ phi
    lin_ref = 2.0 * cg.T @ q_bar
    lo = np.full(nx, -np.inf) if state_lower is None else np.asarray(state_lower, dtype=np.float64)
    hi = np.full(nx, np.inf) if state_upper is None else np.asarray(state_upper, dtype=np.float64)
    bounded = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
    select = np.concatenate([k * nx + bounded for k in range(n)]) if bounded.size else np.zeros(0, dtype=int)
    rows = gamma[select]
    rows_from_state = phi[select]
    u_lo = np.tile(np.broadcast_to(np.asarray(input_lower, dtype=np.float64), (nu,)), n)
    u_hi = np.tile(np.broadcast_to(np.asarray(input_upper, dtype=np.float64), (nu,)), n)
    return CondensedMPC(
        horizon=n,
        n_states=nx,
        n_inputs=nu,
        n_outputs=ny,
        hessian=hessian,
        state_map=phi,
        input_map=gamma,
        linear_from_state=lin_state,
        linear_from_reference=lin_ref,
        rows=rows,
        rows_from_state=rows_from_state,
        row_lower_base=np.tile(lo[bounded], n),
        row_upper_base=np.tile(hi[bounded], n),
        input_lower=u_lo,
        input_upper=u_hi,
    )
