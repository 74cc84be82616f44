"""Solvers of the multi-objective IK (paper eq. 1) over a list of objectives.

    min_q  C(q) = sum_k 0.5 * e_k(q)^T diag(w_k) e_k(q)      s.t.  q_lb <= q <= q_ub

Three methods share one problem assembly (:class:`Problem`) and know nothing about
individual objectives:

- ``"fast"``: bounded Levenberg-Marquardt with a quasi-Newton estimate of the second-order
  term; each step minimises the damped model exactly on the joint box (small active-set QP)
  and is accepted only if C decreases.
- ``"slsqp"``: the paper's method, ``scipy.optimize.minimize(method="SLSQP")`` with the
  analytic gradient from pinocchio Jacobians.
- ``"dls"``: weighted damped least squares (Buss 2004), joint limits by clipping; the
  paper's baseline.

The joint bounds of a solve are one :class:`routing.ik.limits.ConfigurationLimit` (the
model's, or ``bounds``): every method keeps its iterates in that box through it.

All methods warm-start from ``q0`` (clipped into the bounds), always return joints within
the bounds, and never raise for an unreachable target: they return their solution and its
residual (for "fast" and "slsqp" the best point found; DLS returns its last iterate).
``weighted_error`` is sqrt(2 C) (no unit), as in the paper's Fig. 6.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from scipy.linalg import lapack
from scipy.optimize import minimize

from routing.errors import IKError, choices
from routing.ik.limits import ConfigurationLimit
from routing.ik.model import RobotKinematics
from routing.ik.objectives import AffineTerms, Objective
from routing.ik.terms import PointTerm, RotationErrorTerm, TermBatch

METHODS: tuple[str, ...] = ("fast", "slsqp", "dls")
#: Default iteration limits per method (SLSQP: the authors' 1000).
DEFAULT_MAX_ITER: dict[str, int] = {"fast": 100, "slsqp": 1000, "dls": 200}
#: Default tolerances: fast = relative decrease of C; slsqp = SLSQP ftol (the authors' 1e-8);
#: dls = joint step norm (rad).
DEFAULT_TOL: dict[str, float] = {"fast": 1e-6, "slsqp": 1e-8, "dls": 1e-6}
#: Levenberg-Marquardt: initial damping (relative to max diag(A^T A)) and the smallest
#: factor it shrinks by after a good step.
LM_LAMBDA0 = 1e-4
LM_DECREASE = 1.0 / 3.0
#: Damping of the DLS baseline (on the weighted Jacobian).
DLS_DAMPING = 0.1


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK solve.

    ``q_rad``: joints (``kin.joint_names`` order), always within the bounds.
    ``weighted_error``: sqrt(2 C) at ``q_rad``. ``errors``: each objective's unweighted
    error vector at ``q_rad``, in the order of the objectives. ``converged``: the method's
    stopping test was met (a local optimum of C, not necessarily C = 0); ``status`` says
    why it stopped.
    """

    q_rad: np.ndarray
    weighted_error: float
    iterations: int
    status: str
    converged: bool
    method: str
    errors: tuple[np.ndarray, ...] = ()


class Problem:
    """Stacked weighted residual r(q) = sqrt(w) * e(q) of a list of objectives.

    Works in the model's joint order: C(q) = 0.5 * r.r and dC/dq = A^T r with A = dr/dq.
    Rows of zero weight stay in (as zeros); they change neither C nor A^T A.

    Objectives that describe their error by :meth:`Objective.affine_terms` are evaluated
    together, batched (:class:`routing.ik.terms.TermBatch`: one FK, shared terms computed
    once); the others through :meth:`Objective.evaluate` on a :class:`KinematicState`.
    """

    def __init__(self, kin: RobotKinematics, objectives: Sequence[Objective]) -> None:
        if isinstance(objectives, Objective):
            objectives = [objectives]
        if not isinstance(objectives, (list, tuple)) or not objectives:
            raise IKError("objectives: expected a non-empty list of Objective instances")
        fids = kin.frame_ids
        self.objectives: tuple[Objective, ...] = tuple(objectives)
        rows: list[tuple[Objective, slice]] = []
        weights = []
        m = 0
        for k, obj in enumerate(self.objectives):
            if type(obj) not in _OBJECTIVE_TYPES:
                if not isinstance(obj, Objective):
                    raise IKError(f"objectives[{k}]: expected an Objective, got "
                                  f"{type(obj).__name__}")
                _OBJECTIVE_TYPES.add(type(obj))
            for f in obj.frames:
                if f not in fids:
                    raise IKError(
                        f"objectives[{k}] ({obj.name}): frame {f!r} is not in the robot "
                        f"model {kin.path.name}; {choices(fids)}"
                    )
            w = obj.weight
            d = obj.dim
            if w.shape != (d,):
                raise IKError(f"objectives[{k}] ({obj.name}).weight: expected shape ({d},), "
                              f"got {w.shape}")
            rows.append((obj, slice(m, m + d)))
            weights.append(w)
            m += d
        self.kin = kin
        self.m = m
        self.n = kin.nq
        self._rows = tuple(rows)
        self.sqrt_w = np.sqrt(np.concatenate(weights))
        self._sqrt_w_col = self.sqrt_w[:, None]
        self._last_q: np.ndarray | None = None
        self._last_t = np.zeros(0)
        self._last_other: list[np.ndarray] = []
        self._compile(kin)

    def _compile(self, kin: RobotKinematics) -> None:
        """Split the objectives into the batched part (e = C_aug [t; 1], t the stacked
        kinematic terms; point terms with equal structure keys computed once) and the rest
        (evaluated one by one). The structure (TermBatch, C) is cached in
        ``kin.solver_cache``; per problem only offsets and rotation targets are read."""
        offset = np.zeros(self.m)
        parts: list[tuple[int, int]] = []
        forms: list[tuple[int, AffineTerms]] = []
        targets: list[np.ndarray] = []
        others = []
        for k, (obj, rows) in enumerate(self._rows):
            form = obj.affine_terms()
            if form is None:
                if type(obj).evaluate is Objective.evaluate:
                    raise IKError(f"objectives[{k}] ({obj.name}): {type(obj).__name__} "
                                  "implements neither affine_terms() nor evaluate()")
                others.append((obj, rows))
                continue
            info: Any = form.solver_info
            if info is None:
                info = form.solver_info = _form_info(k, obj, form)
            offset[rows] = form.offset
            parts.append((rows.start, info[0]))
            forms.append((rows.start, form))
            targets.extend(info[1])
        self._batch = None
        if parts:
            key = ("problem", self.m, tuple(parts))
            cached: Any = kin.solver_cache.get(key)
            if cached is None:
                if len(kin.solver_cache) > 256:
                    kin.solver_cache.clear()
                cached = kin.solver_cache[key] = _build_structure(kin, self.m, forms)
            self._batch, C = cached
            self._C_aug = np.concatenate((C, offset[:, None]), axis=1)  # e = C_aug [t; 1]
            self._Cw_aug = self._sqrt_w_col * self._C_aug
            self._Cw = np.ascontiguousarray(self._Cw_aug[:, :-1])
            self._target_R = np.array(targets) if targets else np.zeros((0, 3, 3))
        self._others = tuple(others)
        self._other_frames = tuple(sorted({f for obj, _ in others for f in obj.frames}))

    def _evaluate(self, q: np.ndarray, jacobian: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """(r, dr/dq or None) at q, fresh arrays; keeps what :meth:`errors` needs."""
        A = None
        if self._batch is not None:
            t, T = self._batch.evaluate(q, jacobian, self._target_R)
            r = self._Cw_aug.dot(t)  # sqrt(w) (offset + C t)
            if jacobian:
                A = self._Cw.dot(T)
            self._last_t = t.copy()
        else:
            r = np.zeros(self.m)
            if jacobian:
                A = np.zeros((self.m, self.n))
        if self._others:
            state = self.kin.state(q, jacobian, self._other_frames)
            sw = self._sqrt_w_col
            e_other = []
            for obj, rows in self._others:
                ek, Jk = obj.evaluate(state, jacobian)
                r[rows] = ek * self.sqrt_w[rows]
                e_other.append(np.array(ek, dtype=float))
                if A is not None:  # = jacobian
                    np.multiply(sw[rows], cast(np.ndarray, Jk), out=A[rows])
            self._last_other = e_other
        self._last_q = q.copy()
        return r, A

    def residual(self, q: np.ndarray) -> np.ndarray:
        """r(q), shape (m,), a fresh array."""
        return self._evaluate(q, False)[0]

    def residual_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(r(q), dr/dq), shapes (m,) and (m, n), fresh arrays."""
        r, A = self._evaluate(q, True)
        return r, cast(np.ndarray, A)

    def error_vector(self, q: np.ndarray) -> np.ndarray:
        """Unweighted stacked error e(q) (m,), a fresh array (reuses the last evaluation
        if it was at q)."""
        if self._last_q is None or self._last_q.tobytes() != np.asarray(q, dtype=float).tobytes():
            self._evaluate(q, False)
        e = self._C_aug.dot(self._last_t) if self._batch is not None else np.zeros(self.m)
        for (_, rows), ek in zip(self._others, self._last_other, strict=True):
            e[rows] = ek
        return e

    def errors(self, q: np.ndarray) -> tuple[np.ndarray, ...]:
        """Unweighted error of every objective at q (copies)."""
        e = self.error_vector(q)
        return tuple(e[rows] for _, rows in self._rows)


#: Objective subclasses already checked by Problem (isinstance on an ABC is slow).
_OBJECTIVE_TYPES: set[type] = set()
#: structure of an AffineTerms (dim, ((row, coef, term structure key), ...)) -> its id
_FORM_IDS: dict[tuple, int] = {}
_NEXT_FORM_ID = itertools.count()


def _form_info(k: int, obj: Objective, form: AffineTerms) -> tuple[int, list[np.ndarray]]:
    """Validate an objective's AffineTerms once; (structure id, rotation targets)."""
    where = f"objectives[{k}] ({obj.name}).affine_terms()"
    off = form.offset
    if not isinstance(off, np.ndarray) or off.shape != (obj.dim,):
        raise IKError(f"{where}.offset: expected an array of shape ({obj.dim},)")
    sig, targets = [], []
    for entry in form.terms:
        if not (isinstance(entry, tuple) and len(entry) == 3):
            raise IKError(f"{where}.terms: expected (row, coef, term) tuples, got {entry!r}")
        row, coef, term = entry
        if type(term) is RotationErrorTerm:
            targets.append(term.target_R)
        elif type(term) is not PointTerm:
            raise IKError(f"{where}: expected PointTerm or RotationErrorTerm, got "
                          f"{type(term).__name__}")
        if not (type(row) is int and 0 <= row <= obj.dim - 3):
            raise IKError(f"{where}: term row {row!r} outside 0..{obj.dim - 3}")
        sig.append((row, float(coef), term.skey))
    key = (obj.dim, tuple(sig))
    fid = _FORM_IDS.get(key)
    if fid is None:
        if len(_FORM_IDS) > 4096:  # bounded; ids are never reused (a counter)
            _FORM_IDS.clear()
        fid = _FORM_IDS[key] = next(_NEXT_FORM_ID)
    return fid, targets


def _build_structure(kin: RobotKinematics, m: int, forms: list[tuple[int, AffineTerms]]
                     ) -> tuple[TermBatch, np.ndarray]:
    """TermBatch of the distinct terms (points by structure key, then rotations in order)
    and C (m, 3K) with e = offset + C t; ``forms``: (first row, AffineTerms)."""
    index: dict[tuple, int] = {}
    points: list[PointTerm] = []
    rotations: list[RotationErrorTerm] = []
    entries: list[tuple[int, float, int, int]] = []  # (row, coef, kind, i)
    for start, form in forms:
        for row, coef, term in form.terms:
            if isinstance(term, PointTerm):  # exactly PointTerm (checked by _form_info)
                i = index.get(term.skey)
                if i is None:
                    i = index[term.skey] = len(points)
                    points.append(term)
                entries.append((start + row, float(coef), 0, i))
            else:
                entries.append((start + row, float(coef), 1, len(rotations)))
                rotations.append(term)
    P = len(points)
    C = np.zeros((m, 3 * (P + len(rotations))))
    eye = np.arange(3)
    for row, coef, kind, i in entries:
        C[row + eye, 3 * (i + kind * P) + eye] += coef
    batch = TermBatch(kin, [(t.frame, t.ref, t.point) for t in points],
                      [(t.frame, t.ref) for t in rotations])
    return batch, C


# ---------------------------------------------------------------------------------------
_posv = lapack.get_lapack_funcs("posv", (np.eye(2),))
_nnz = np.count_nonzero  # much cheaper than ndarray.any() on small arrays


@functools.cache
def _eye(n: int) -> np.ndarray:
    """Identity (n, n), shared: read only."""
    out = np.eye(n)
    out.flags.writeable = False
    return out


@functools.cache
def _no_fixed(n: int) -> np.ndarray:
    """All-False mask (n,), shared: read only."""
    out = np.zeros(n, dtype=bool)
    out.flags.writeable = False
    return out


def _clip(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """np.clip without its Python-level overhead."""
    return np.minimum(np.maximum(x, lo), hi)


def _spd_try(H: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, bool]:
    """Solve H x = b by Cholesky; (x, True), or (garbage, False) if H is not PD.
    H (symmetric, C-contiguous) is overwritten: passing it as the Fortran-ordered H.T
    spares LAPACK's copy (H = H.T)."""
    _, x, info = _posv(H.T, b, overwrite_a=True)
    return x, info == 0


def _spd_solve(H: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve H x = b for symmetric positive definite H (LAPACK posv, no checks)."""
    _, x, info = _posv(H, b)
    if info != 0:
        return np.linalg.lstsq(H, b, rcond=None)[0]
    return x


def box_qp(H: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray,
           max_iter: int | None = None, x_start: np.ndarray | None = None) -> np.ndarray:
    """Minimise 0.5 x^T H x + g^T x subject to lo <= x <= hi (H positive definite, lo <= 0 <= hi).

    Active-set method: variables at a bound with the gradient pointing out (and those that
    ``x_start``, e.g. the unconstrained minimiser, puts outside the box) start fixed; solve
    on the free variables, fix those that leave the box at the bound, release the fixed one
    whose multiplier has the most wrong sign; at most ``max_iter`` (default 3 n) rounds. The
    result is always within the box.
    """
    n = g.shape[0]
    at_lo = (lo >= 0.0) & (g > 0.0)
    at_hi = (hi <= 0.0) & (g < 0.0)
    if x_start is not None:
        at_lo |= x_start < lo
        at_hi |= x_start > hi
    x = np.zeros(n)
    for _ in range(max_iter or 3 * n):
        fixed = at_lo | at_hi
        if _nnz(fixed):
            x = np.where(at_lo, lo, np.where(at_hi, hi, 0.0))
            Hm = H.copy()
            Hm[fixed] = 0.0
            Hm[:, fixed] = 0.0
            Hm[fixed, fixed] = 1.0
            rhs = -g - H.dot(x)
            rhs[fixed] = x[fixed]
            x = _spd_solve(Hm, rhs)
        else:
            x = _spd_solve(H, -g)
        new_lo = x < lo
        new_hi = x > hi
        if _nnz(new_lo) or _nnz(new_hi):
            at_lo |= new_lo
            at_hi |= new_hi
            continue
        if not _nnz(fixed):
            return x
        # multiplier of a fixed variable: (H x + g) must point out of the box
        wrong = (H.dot(x) + g) * (at_hi.astype(float) - at_lo)
        j = int(np.argmax(wrong))
        if wrong[j] <= 1e-12 * (1.0 + abs(g[j])):
            return _clip(x, lo, hi)
        at_lo[j] = at_hi[j] = False
    return _clip(x, lo, hi)


def _prepare(kin: RobotKinematics, q0: object, objectives, bounds
             ) -> tuple[Problem, np.ndarray, ConfigurationLimit]:
    """The problem, the warm start clipped into the limits, and the limits of a solve."""
    if not isinstance(kin, RobotKinematics):
        raise IKError(f"kin: expected a RobotKinematics, got {type(kin).__name__}")
    q_pub = kin.check_q(q0, "q0")
    problem = Problem(kin, objectives)
    limit = ConfigurationLimit.from_model(kin, bounds)
    return problem, limit.clip(kin.to_model_q(q_pub)), limit


def _result(problem: Problem, q: np.ndarray, it: int, status: str, converged: bool,
            method: str) -> IKResult:
    e = problem.error_vector(q)
    errors = tuple(e[rows] for _, rows in problem._rows)
    re = e * problem.sqrt_w
    return IKResult(q_rad=problem.kin.from_model_q(q), weighted_error=math.sqrt(float(re.dot(re))),
                    iterations=it, status=status, converged=converged, method=method,
                    errors=errors)


# ---------------------------------------------------------------------------------------
def solve_fast(kin: RobotKinematics, q0: np.ndarray, objectives: Sequence[Objective],
               max_iter: int | None = None, tol: float | None = None,
               bounds: tuple[np.ndarray, np.ndarray] | None = None) -> IKResult:
    """Bounded Levenberg-Marquardt with a structured quasi-Newton term.

    Model Hessian: A^T A + S + lam I, where S estimates the second-order part
    sum_i r_i d2r_i/dq2 by the structured secant update of Dennis, Gay and Welsch (1981)
    (this part matters here: the objectives conflict, so r does not vanish at the optimum
    and plain Gauss-Newton converges slowly). Each step minimises that model over the joint
    box (:func:`box_qp`) and is kept only if C decreases (a rejected step also resets S to
    zero, i.e. back to Gauss-Newton). Stops when an accepted step, or
    the model's next step, decreases C by less than ``tol`` * C (default 1e-6), or when no
    descent step is left on the box (first-order optimal). ``iterations`` counts the trial
    points evaluated.
    """
    problem, q, limit = _prepare(kin, q0, objectives, bounds)
    max_iter = DEFAULT_MAX_ITER["fast"] if max_iter is None else int(max_iter)
    tol = DEFAULT_TOL["fast"] if tol is None else float(tol)
    n = problem.n
    r, A = problem.residual_jacobian(q)
    cost = 0.5 * float(r.dot(r))
    H = A.T.dot(A)
    g = A.T.dot(r)
    scale = float(H.diagonal().max()) if problem.m else 0.0
    if not scale > 0.0:
        return _result(problem, q, 0, "no sensitivity (zero Jacobian)", True, "fast")
    lam = LM_LAMBDA0 * scale
    lam_min = 1e-14 * scale
    nu = 2.0
    eye = _eye(n)
    S: np.ndarray | None = None  # second-order estimate (None: zero, Gauss-Newton)
    B = H  # model Hessian without damping: H + S
    mg = -g
    no_fixed = _no_fixed(n)
    was_fixed = fixed = no_fixed
    # joints at a bound (kept up to date from the steps instead of recomputed)
    at_lo, at_hi = limit.at_bounds(q)
    on_bound = bool(_nnz(at_lo) or _nnz(at_hi))
    status, converged = "max_iter", False
    it = 0
    while it < max_iter:
        it += 1
        if cost == 0.0:
            status, converged = "converged (zero cost)", True
            break
        # guess of the active set: joints at a bound whose gradient points out of the box,
        # or that the previous step's box QP kept at the bound
        any_fixed = False
        if on_bound:
            fixed = (at_lo & (g > 0.0)) | (at_hi & (g < 0.0)) | ((at_lo | at_hi) & was_fixed)
            any_fixed = bool(_nnz(fixed))
        if any_fixed:
            rhs = mg.copy()
            rhs[fixed] = 0.0
        else:
            rhs = mg
        while True:  # damping that makes the model positive definite
            Mf = B + lam * eye
            if any_fixed:
                Mf[fixed] = 0.0
                Mf[:, fixed] = 0.0
                Mf[fixed, fixed] = 1.0
            _, dq, info = _posv(Mf.T, rhs, overwrite_a=True)  # = _spd_try, inlined
            if info == 0:
                break
            lam = max(4.0 * lam, 1e-8 * scale)
        q_new = q + dq
        exact = not limit.outside(q_new)
        if exact and any_fixed:  # KKT: the fixed joints' multipliers must push outward
            mult = ((B[fixed].dot(dq) + lam * dq[fixed] + g[fixed])
                    * np.where(at_lo[fixed], 1.0, -1.0))
            exact = not _nnz(mult < 0.0)
        if exact:
            step_fixed = fixed if any_fixed else no_fixed
            # M dq = -g on the free joints and dq = 0 on the fixed ones, hence
            # dq.B.dq = -g.dq - lam dq.dq
            pred = 0.5 * (lam * float(dq.dot(dq)) + float(mg.dot(dq)))
        else:  # solve the model on the box exactly (needs the full model PD)
            while not _spd_try(B + lam * eye, g)[1]:
                lam = max(4.0 * lam, 1e-8 * scale)
            dq = box_qp(B + lam * eye, g, *limit.step_box(q), x_start=dq)
            q_new = limit.clip(q + dq)  # guard against rounding at the bounds
            dq = q_new - q
            new_lo, new_hi = limit.at_bounds(q_new)
            step_fixed = new_lo | new_hi
            pred = float(mg.dot(dq)) - 0.5 * float(dq.dot(B.dot(dq)))
        if not pred > 0.0:
            if S is not None:  # the secant term spoilt the model: retry with Gauss-Newton
                S, B = None, H
                it -= 1  # no trial point evaluated
                continue
            # Gauss-Newton model without descent on the box: first-order optimal, unless the
            # projected gradient says otherwise (then damp more: the step tends to -g / lam)
            q_lo, q_hi = limit.at_bounds(q)
            pg = np.where(q_lo, np.minimum(g, 0.0), np.where(q_hi, np.maximum(g, 0.0), g))
            if float(np.abs(pg).max()) > 1e-9 * scale and lam < 1e16 * scale:
                lam *= 10.0
                it -= 1
                continue
            status, converged, it = "converged (no descent step)", True, it - 1
            break
        if pred <= tol * cost and nu == 2.0:  # model step after an accepted one: done
            status, converged, it = "converged (predicted decrease < tol)", True, it - 1
            break
        r_new, A_new = problem.residual_jacobian(q_new)
        cost_new = 0.5 * float(r_new.dot(r_new))
        rho = (cost - cost_new) / pred
        if rho > 0.0:
            g_new = r_new.dot(A_new)
            # (A_new - A)^T r_new = g_new - A^T r_new
            S = _structured_secant(S, dq, g_new - g, g_new - r_new.dot(A))
            decrease = cost - cost_new
            q, cost, r, A, g = q_new, cost_new, r_new, A_new, g_new
            mg = -g
            was_fixed = step_fixed
            if exact:
                if on_bound:  # only the fixed joints stayed at their bounds
                    at_lo = at_lo & step_fixed
                    at_hi = at_hi & step_fixed
                    on_bound = any_fixed
            else:
                at_lo, at_hi = limit.at_bounds(q)
                on_bound = bool(_nnz(at_lo) or _nnz(at_hi))
            H = A.T.dot(A)
            B = H + S
            lam = max(lam * max(LM_DECREASE, 1.0 - (2.0 * rho - 1.0) ** 3), lam_min)
            nu = 2.0
            if decrease <= tol * cost:
                status, converged = "converged (cost decrease < tol)", True
                break
        else:
            lam *= nu
            nu *= 2.0
            S, B = None, H  # the secant term misled the model: restart from Gauss-Newton
            if lam > 1e16 * scale:
                status, converged = "converged (damping limit)", True
                break
    return _result(problem, q, it, status, converged, "fast")


def _structured_secant(S: np.ndarray | None, s: np.ndarray, y: np.ndarray, y_sharp: np.ndarray
                       ) -> np.ndarray:
    """Dennis-Gay-Welsch update of the second-order term S (sized as in NL2SOL).

    ``S``: the current estimate (None: zero); ``s``: step; ``y``: change of the gradient
    A^T r; ``y_sharp`` = (A_new - A)^T r_new, the part of ``y`` that S should explain.
    Skipped when s.y <= 0 (no curvature info). Returns a new array.
    """
    if S is None:
        sy = float(s.dot(y))
        if not sy > 1e-300:
            return np.zeros((s.shape[0], s.shape[0]))
        w = y_sharp / sy
        S_prev: np.ndarray | float = 0.0
    else:
        Ss = S.dot(s)
        sy, s_ys, sSs = np.array((y, y_sharp, Ss)).dot(s).tolist()
        if not sy > 1e-300:
            return S
        if sSs != 0.0:
            tau = abs(s_ys) / abs(sSs)
            if tau < 1.0:
                S = tau * S
                Ss *= tau
        w = (y_sharp - Ss) / sy
        S_prev = S
    # S + w y^T + y w^T - (w.s / s.y) y y^T  =  S + [w, y]^T [y, w - c y]  (one product)
    V1 = w - (float(w.dot(s)) / sy) * y
    return np.array((w, y)).T.dot(np.array((y, V1))) + S_prev


def solve_sqp(kin: RobotKinematics, q0: np.ndarray, objectives: Sequence[Objective],
              max_iter: int | None = None, tol: float | None = None,
              bounds: tuple[np.ndarray, np.ndarray] | None = None) -> IKResult:
    """The paper's SLSQP (scipy) with analytic gradients; ``tol`` is SLSQP's ftol."""
    problem, q, limit = _prepare(kin, q0, objectives, bounds)
    max_iter = DEFAULT_MAX_ITER["slsqp"] if max_iter is None else int(max_iter)
    tol = DEFAULT_TOL["slsqp"] if tol is None else float(tol)

    def fun(x: np.ndarray) -> tuple[float, np.ndarray]:
        x = limit.clip(x)
        r, A = problem.residual_jacobian(x)
        return 0.5 * float(r @ r), A.T @ r

    res = minimize(fun, q, jac=True, method="SLSQP", bounds=limit.scipy_bounds(),
                   options={"ftol": tol, "maxiter": max_iter})
    q_sol = limit.clip(np.asarray(res.x, dtype=float))
    return _result(problem, q_sol, int(res.nit), str(res.message), bool(res.success), "slsqp")


def solve_dls(kin: RobotKinematics, q0: np.ndarray, objectives: Sequence[Objective],
              max_iter: int | None = None, tol: float | None = None,
              bounds: tuple[np.ndarray, np.ndarray] | None = None,
              damping: float = DLS_DAMPING) -> IKResult:
    """Weighted damped least squares (Buss 2004), joint limits by clipping.

    Step: dq = (A^T A + damping^2 I)^-1 A^T (-r) (= A^T (A A^T + damping^2 I)^-1 (-r)),
    then q <- clip(q + dq). Stops when the clipped joint step is below ``tol`` rad and
    returns the last iterate (as the classical method; clipping can make it worse than q0).
    """
    problem, q, limit = _prepare(kin, q0, objectives, bounds)
    max_iter = DEFAULT_MAX_ITER["dls"] if max_iter is None else int(max_iter)
    tol = DEFAULT_TOL["dls"] if tol is None else float(tol)
    if not (np.isfinite(damping) and damping > 0):
        raise IKError(f"damping: expected a finite number > 0, got {damping!r}")
    reg = damping**2 * np.eye(problem.n)
    status, converged = "max_iter", False
    it = 0
    while it < max_iter:
        it += 1
        r, A = problem.residual_jacobian(q)
        dq = _spd_solve(A.T.dot(A) + reg, -(A.T.dot(r)))
        q_new = limit.clip(q + dq)
        step = float(np.linalg.norm(q_new - q))
        q = q_new
        if step < tol:
            status, converged = "converged (step < tol)", True
            break
    return _result(problem, q, it, status, converged, "dls")


_SOLVERS = {"fast": solve_fast, "slsqp": solve_sqp, "dls": solve_dls}


def solve(kin: RobotKinematics, q0: np.ndarray, objectives: Sequence[Objective],
          method: str = "fast", max_iter: int | None = None, tol: float | None = None,
          bounds: tuple[np.ndarray, np.ndarray] | None = None) -> IKResult:
    """Solve eq. (1) for ``objectives`` from ``q0`` (``kin.joint_names`` order, rad).

    ``method``: "fast" (bounded LM, default), "slsqp" (the paper's) or "dls" (baseline).
    ``bounds``: optional (lower_rad, upper_rad) replacing the model's joint bounds.
    """
    if method not in _SOLVERS:
        raise IKError(f"method: unknown IK method {method!r}; {choices(METHODS)}")
    return _SOLVERS[method](kin, q0, objectives, max_iter=max_iter, tol=tol, bounds=bounds)
