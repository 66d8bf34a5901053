"""Sparse direct solves behind one small interface: ``factorize(U)`` then ``solve(B)``,
where U is the upper triangle (CSR) of a symmetric matrix A.

The tangents of the energy terms are symmetric (closed-form Hessians), possibly
indefinite (pressure stiffness, unstable branches), and their sparsity pattern stays the
same for a whole run: the fill-reducing ordering and symbolic analysis are computed once
per pattern and reused by every Newton iteration, Levenberg–Marquardt retry and load step.

* ``pardiso``: Intel MKL PARDISO (``pypardiso``, optional), real symmetric indefinite
  (Bunch–Kaufman with pivot perturbation and iterative refinement), nested-dissection
  ordering (METIS), multithreaded (MKL's threads: all cores).
* ``superlu``: scipy's SuperLU in symmetric mode with a minimum-degree ordering
  (always available; its ordering is recomputed with each factorization).

:func:`make_solver` picks the first available of ``pardiso``, ``superlu``.
:func:`solve_bordered` solves the volume-controlled system [A −b; −bᵀ g] with one
factorization of A and two right-hand sides (a Schur complement on the border).
"""

from __future__ import annotations

import contextlib
import functools
import glob
import os
import sys
import threading

import numpy as np
import scipy.sparse as sp


class SingularMatrix(RuntimeError):
    """The factorization broke down (a zero pivot)."""


class Pattern:
    """A CSR sparsity pattern that matrices with a subset of its entries are mapped onto.

    scipy drops entries that sum to exactly zero (a contact node that does not touch), so
    the pattern of an assembled tangent flickers; mapping each matrix onto the union of the
    patterns seen keeps one symbolic analysis for the run.
    """

    def __init__(self, a: sp.csr_matrix):
        self.n = a.shape[0]
        self.indptr, self.indices = a.indptr.copy(), a.indices.copy()
        self._keys = self._key(a)

    def _key(self, a: sp.csr_matrix) -> np.ndarray:
        rows = np.repeat(np.arange(a.shape[0], dtype=np.int64), np.diff(a.indptr))
        return rows * self.n + a.indices

    def embed(self, a: sp.csr_matrix) -> np.ndarray | None:
        """The values of ``a`` on this pattern, or None if ``a`` has an entry outside it."""
        if a.shape[0] != self.n:
            return None
        if np.array_equal(a.indptr, self.indptr) and np.array_equal(a.indices, self.indices):
            return a.data.copy()
        keys = self._key(a)
        pos = np.searchsorted(self._keys, keys)
        if np.any(pos >= len(self._keys)) or np.any(self._keys[np.minimum(pos, len(self._keys) - 1)] != keys):
            return None
        data = np.zeros(len(self._keys))
        data[pos] = a.data
        return data

    def union(self, a: sp.csr_matrix) -> "Pattern":
        ones = sp.csr_matrix((np.ones(len(self.indices)), self.indices, self.indptr), shape=a.shape)
        both = ones + sp.csr_matrix((np.ones(a.nnz), a.indices, a.indptr), shape=a.shape)
        both.sort_indices()
        return Pattern(both)


class PardisoSolver:
    """MKL PARDISO through pypardiso's ctypes binding, symmetric indefinite (mtype −2)."""

    name = "pardiso"

    def __init__(self):
        self._pattern = None  # first: close() runs from __del__ even when loading MKL fails
        # MKL's OpenMP workers spin for 200 ms after each call by default, and take the
        # second core from the threaded membrane kernels that run between factorizations:
        # 10 ms (plates n = 160, contact phase: 6.2 s → 5.6 s; the same at n = 40).  It must
        # be set before MKL starts its threads; a value the user set is kept.
        os.environ.setdefault("KMP_BLOCKTIME", "10")
        # pypardiso's import otherwise searches all of sys.prefix recursively for MKL (0.4 s
        # and more, once per process), so the path is set before it; a virtual environment
        # made with --system-site-packages has it under base_prefix
        found = [path for prefix in dict.fromkeys((sys.prefix, sys.base_prefix))
                 for path in sorted(glob.glob(os.path.join(prefix, "lib", "libmkl_rt*")), key=len)]
        if found:
            os.environ.setdefault("PYPARDISO_MKL_RT", found[0])
        import pypardiso

        self._p = pypardiso.PyPardisoSolver(mtype=-2)
        # user-set parameters: METIS nested dissection, iterative refinement only after
        # perturbed pivots, pivot perturbation 1e-8, no scaling or matching, Bunch–Kaufman,
        # the two-level parallel factorization (n = 160 plates tangent, 2 threads: 43 ms
        # against 52 ms for the one-level; the same at n = 40)
        for i, v in ((1, 1), (2, 2), (8, 0), (10, 8), (11, 0), (12, 0), (13, 0), (21, 1), (24, 1)):
            self._p.set_iparm(i, v)
        self._upper = None
        self.analyses = 0

    def factorize(self, upper: sp.csr_matrix) -> None:
        """Factorize the symmetric matrix whose upper triangle is ``upper``."""
        upper = sp.csr_matrix(upper)
        upper.sort_indices()
        data = self._pattern.embed(upper) if self._pattern is not None else None
        if data is None:
            if self._pattern is not None:
                self._p.free_memory(everything=True)
            same_size = self._pattern is not None and self._pattern.n == upper.shape[0]
            self._pattern = self._pattern.union(upper) if same_size else Pattern(upper)
            data = self._pattern.embed(upper)
            self._upper = sp.csr_matrix((data, self._pattern.indices, self._pattern.indptr), shape=upper.shape)
            self._call(self._upper, 11, np.zeros((upper.shape[0], 1)))
            self.analyses += 1
        else:
            self._upper = sp.csr_matrix((data, self._pattern.indices, self._pattern.indptr), shape=upper.shape)
        self._call(self._upper, 22, np.zeros((upper.shape[0], 1)))

    def close(self) -> None:
        """Free MKL's copy of the factorization (pypardiso keeps it until told)."""
        if self._pattern is not None:
            try:
                self._p.free_memory(everything=True)
            except Exception:  # the library may already be unloaded at interpreter exit
                pass
            self._pattern = None

    def __del__(self):
        self.close()

    def solve(self, b: np.ndarray) -> np.ndarray:
        b = np.asfortranarray(np.asarray(b, float))
        return self._call(self._upper, 33, b)

    def _call(self, a, phase, b):
        from pypardiso.pardiso_wrapper import PyPardisoError

        self._p.set_phase(phase)
        try:
            x = self._p._call_pardiso(a, b)
        except PyPardisoError as exc:
            if getattr(exc, "value", None) == -4:  # zero pivot
                raise SingularMatrix(str(exc)) from None
            raise RuntimeError(f"PARDISO failed in phase {phase}: {exc}") from None
        return x


class SuperLUSolver:
    """scipy SuperLU in symmetric mode (diagonal pivots preferred, threshold 0.1;
    minimum-degree ordering of AᵀA + A's pattern): half the fill of the default COLAMD on
    these tangents.  A factorization that fails is retried with partial pivoting.
    ``analyses`` counts factorizations (SuperLU has no separate symbolic phase here)."""

    name = "superlu"

    def __init__(self):
        self._lu = None
        self.analyses = 0

    def close(self) -> None:
        self._lu = None

    def factorize(self, upper: sp.csr_matrix) -> None:
        """Factorize the symmetric matrix whose upper triangle is ``upper``."""
        upper = sp.csr_matrix(upper)
        a = (upper + upper.T - sp.diags(upper.diagonal())).tocsc()
        self.analyses += 1
        try:
            import scipy.sparse.linalg as spla  # the fallback's alone: 0.2 s of every start-up

            self._lu = spla.splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1,
                                 options={"SymmetricMode": True})
        except RuntimeError:
            try:
                self._lu = spla.splu(a, permc_spec="MMD_AT_PLUS_A")
            except RuntimeError as exc:
                raise SingularMatrix(str(exc)) from None

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self._lu.solve(np.asarray(b, float))


SOLVERS = {"pardiso": PardisoSolver, "superlu": SuperLUSolver}


@functools.lru_cache(maxsize=1)
def default_name() -> str:
    """The solver ``make_solver("auto")`` picks here."""
    return make_solver("auto").name


def available() -> list[str]:
    """The linear solvers this installation can use, fastest first."""
    names = []
    for name, cls in SOLVERS.items():
        try:
            cls()
        except (ImportError, OSError):
            continue
        names.append(name)
    return names


def make_solver(name: str = "auto"):
    """A fresh solver: ``auto`` (the fastest available), ``pardiso`` or ``superlu``."""
    if name == "auto":
        for cls in SOLVERS.values():
            try:
                return cls()
            except (ImportError, OSError):
                continue
    if name not in SOLVERS:
        raise ValueError(f"unknown linear solver {name!r}; choose auto or one of {sorted(SOLVERS)}")
    try:
        return SOLVERS[name]()
    except (ImportError, OSError) as exc:
        raise ValueError(f"linear solver {name!r} is not available here ({exc}); "
                         f"available: {available()}") from None


_BLAS_LOCK = threading.Lock()
_blas = {"users": 0, "limiter": None}


@contextlib.contextmanager
def single_threaded_blas():
    """A context in which numpy's OpenBLAS runs on one thread (``threadpoolctl``).

    Its worker threads spin for a while after every threaded call (the dot products of
    Newton's line search and Schur complement are long enough to be threaded), and a
    spinning worker takes the second core from MKL PARDISO's factorization: plates
    n = 160, 58 → 39 ms per factorization and 15 → 10 ms per solve in the run, the
    contact phase 5.4 → 4.3 s.  MKL itself is left alone, and without OpenBLAS nothing
    changes.  The limit is process-wide, so contexts entered from several threads share
    it: the first sets it, the last restores it."""
    from threadpoolctl import ThreadpoolController

    with _BLAS_LOCK:
        if _blas["users"] == 0:
            _blas["limiter"] = ThreadpoolController().select(internal_api="openblas").limit(limits=1)
        _blas["users"] += 1
    try:
        yield
    finally:
        with _BLAS_LOCK:
            _blas["users"] -= 1
            if _blas["users"] == 0:
                _blas["limiter"].restore_original_limits()
                _blas["limiter"] = None


def solve_bordered(solver, b: np.ndarray, g: float, f: np.ndarray, c):
    """Solve [A −b; −bᵀ g] [dq; dp] = [f; c] with ``solver`` holding A's factorization
    (a Schur complement: the border is never assembled); ``f`` (n,) with a scalar ``c``, or
    k right-hand sides at once, ``f`` (n, k) with ``c`` (k,) (the sensitivities).

    With y_f = A⁻¹ f and y_b = A⁻¹ b (one solve, every right-hand side),
    dp = (c + bᵀ y_f) / (g − bᵀ y_b) and dq = y_f + y_b dp.
    """
    y = solver.solve(np.column_stack([f, b]))
    yf, yb = (y[:, 0], y[:, 1]) if np.ndim(f) == 1 else (y[:, :-1], y[:, -1])
    den = g - float(b @ yb)
    if den == 0.0 or not np.isfinite(den):
        raise SingularMatrix("the volume constraint is singular on this tangent")
    if np.ndim(f) == 1:
        dp = (c + float(b @ yf)) / den
        return yf + yb * dp, dp
    dp = (np.asarray(c, float) + b @ yf) / den
    return yf + np.outer(yb, dp), dp
