"""A primal-dual interior-point method for the lifted cone programs of the data-driven designs.

The programs that :func:`hddlib.datadriven.iterations.run_mixed` builds have thousands of small
second-order cones (Theorems IV.1-IV.2 of Bagherieh & Horowitz, one per plant and line), but every
cone sees the controller coefficients ``rho`` only through the factor values of *one* line,
``Z_f = B_f rho`` (the lifting of Eqs. 15-16: a few real numbers per line), plus at most one
private variable (the ``t`` of an H2 bound, Eq. 36) and a few global ones (the margin of stage 1,
the slack of a soft H2 bound). A general sparse solver (Clarabel) factorises a KKT matrix of tens
of thousands of rows at every iteration. Here, with the Nesterov-Todd scalings of the cones, the
Newton system is reduced to a dense one in the few global unknowns:

1. per cone, the scaled rows ``M_c = W_c^{-1} [G_c, e_c]``;
2. the private ``t_c`` eliminated cone by cone, by projecting the rows orthogonally to its column;
3. the Gram matrices of the projected rows summed per line, ``S_f``, and mapped onto the
   coefficients, ``H = sum_f B_f' S_f B_f`` (one matrix product over all lines);
4. the few rows that couple many private variables (``sum_k t_k <= eta``) and the remaining
   equalities kept as unknowns of that dense system, and so are the heaviest rows near the
   optimum (augmented form: a normal matrix that sums rows of weight ``1/mu`` and ``mu`` loses the
   directions only the light ones determine). Its size: the coefficients and a few dozen more.

The iteration is Mehrotra's predictor-corrector method with Nesterov-Todd scaling in the form of
CVXOPT's ``coneqp`` (L. Vandenberghe, "The CVXOPT linear and quadratic cone program solvers",
2010, Secs. 5-7), with Mehrotra's starting-point rule and the stopping rules of Clarabel
(residuals relative to the size of the iterates). There is no homogeneous embedding, hence no infeasibility certificate: a program that
does not converge is reported back (status other than ``"Solved"``) and the caller solves it with
Clarabel, which detects infeasibility. Every iterate is strictly inside the cones; the answer is
re-checked against the assembled program by the caller
(:meth:`hddlib.datadriven.conic.ConicProgram.solve`).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.linalg.blas as blas
import scipy.sparse as sp

from . import _cone_kernels as ck
from ._blas import one_blas_thread

__all__ = ["Lifting", "LiftedIPMFailure", "StructureError", "solve_lifted"]

#: print the iterations (for maintainers)
_TRACE = False
#: Ruiz equilibration passes of the reduced program. Measured on the 13 programs of the SIMO1
#: design: 2 passes 411 IPM iterations, 3: 421, 4: 425, 6: 426.
EQUIL_PASSES: int = 2
#: Iterative refinement of the combined (corrector) direction on the full KKT system, once the
#: complementarity is below this fraction of its starting value; the predictor direction, which
#: only sets the centring, is not refined (the same iterates and 12 % less time on those programs).
REFINE_GAP: float = 1e-3
#: Fraction of the longest step taken; the starting point is CVXOPT's least-squares pair moved
#: into the cones by Mehrotra's LP rule (with lambda_min of each cone). Measured on the 13 programs
#: of the SIMO1 design: CVXOPT's own shift (only when outside the cones) with 0.99, 411 IPM
#: iterations; Mehrotra's with 0.99, 386; with 0.95, 363 (and a program of the sequential test
#: that needed more than 80 iterations took 64).
STEP_FRAC: float = 0.95


class StructureError(ValueError):
    """The program does not have the lifted structure this solver exploits."""


class LiftedIPMFailure(RuntimeError):
    """The lifted interior-point method did not reach its stopping rule.

    ``status`` is the reason (``"MaxIterations"``, ``"InsufficientProgress"``, ``"NumericalError
    (...)"``). :func:`solve_lifted` reports these as its status string (like Clarabel); the caller
    (:meth:`hddlib.datadriven.conic.ConicProgram.solve`) may raise this class to treat them as one
    of the failures it expects, beside :class:`StructureError`, ``np.linalg.LinAlgError`` and
    ``FloatingPointError``.
    """

    def __init__(self, status: str, iterations: int = 0):
        super().__init__(f"lifted IPM: {status} after {iterations} iterations")
        self.status = status
        self.iterations = iterations


@dataclass
class Lifting:
    """Declares ``x[zcols[f, i]] = sum_j B[f, i, j] x[rcols[j]]`` (unscaled variables).

    Attributes
    ----------
    zcols : ndarray
        The lifted columns (variable indices), integer, shape ``(F, nz)``: ``nz`` per line (the
        designs: real and imaginary part of each factor channel, ``nz = 2 V``).
    rcols : ndarray
        The coefficient columns, integer, shape ``(n_rho,)``.
    B : ndarray
        The lifting map, real, shape ``(F, nz, n_rho)``.
    zero_rows : ndarray
        The rows of the zero block that state the lifting, integer positions within that block
        (0 = its first row, in assembly order): they are dropped, the lifted values substituted.
    """

    zcols: np.ndarray
    rcols: np.ndarray
    B: np.ndarray
    zero_rows: np.ndarray


# ----------------------------------------------------------------------------------------------
# second-order cone algebra on arrays (D, L): L cones of dimension D, component-major, cone c of
# true dimension dim[c] (zero padding past it); one compiled pass over the cones each
# (hddlib.datadriven._cone_kernels)
def _group_span(n_groups: int, groups, values):
    """Smallest and largest of ``values`` in each group (``-1`` as the largest of an empty group)."""
    lo = np.full(n_groups, np.iinfo(np.int64).max)
    hi = np.full(n_groups, -1)
    np.minimum.at(lo, groups, values)
    np.maximum.at(hi, groups, values)
    return lo, hi


# ----------------------------------------------------------------------------------------------
class _Reduced:
    """The program in the unknowns ``(x_g, t)``, cone rows in the local coordinates of their line.

    ``x_g = [r, x_loc, x_glob]``: ``r`` the coefficients in orthonormal coordinates of the lifting
    (``Z = B r`` with ``B`` of orthonormal columns over all lines), ``x_loc`` the global variables
    that cone rows use (stage 1's margin), ``x_glob`` the others; ``t`` one private variable per
    cone at most. All cones are padded to one dimension ``D`` with zero rows (a zero row is
    ``s_i = 0`` in the cone: the same feasible set).
    """

    def __init__(self, q, A, b, spec, lift: Lifting, scale):
        A = sp.csr_matrix(A)
        m, n = A.shape
        zcols = np.asarray(lift.zcols, np.int64)
        rcols = np.asarray(lift.rcols, np.int64)
        Fz, nz = zcols.shape
        nr = rcols.size
        Bs = np.asarray(lift.B, float) * scale[rcols][None, None, :] / scale[zcols][:, :, None]
        hvec = np.asarray(b, float)
        # --- row blocks -----------------------------------------------------------------------
        off = 0
        zero_rows = np.zeros(0, np.int64)
        nonneg_rows = np.zeros(0, np.int64)
        soc = []
        for s_ in spec:
            if s_[0] == "z":
                zero_rows = np.arange(off, off + s_[1])
                off += s_[1]
            elif s_[0] == "l":
                nonneg_rows = np.arange(off, off + s_[1])
                off += s_[1]
            else:
                D_, L_ = s_[1], s_[2]
                if L_:
                    soc.append((D_, off, L_))
                off += D_ * L_
        if off != m:
            raise StructureError("cone specification does not match the rows")
        L = sum(s_[2] for s_ in soc)
        D = max([s_[0] for s_ in soc], default=2)
        # padded row index of every SOC row: cone c, position d -> c * D + d
        soc_rows = np.concatenate([np.arange(o, o + D_ * L_) for D_, o, L_ in soc]) if soc else np.zeros(0, int)
        pad_pos = np.concatenate([(np.arange(L_)[:, None] * 0 + np.arange(D_)[None, :]).ravel()
                                  + D * (c0 + np.arange(L_)).repeat(D_)
                                  for (D_, o, L_), c0 in zip(soc, np.cumsum([0] + [s_[2] for s_ in soc])[:-1])]) \
            if soc else np.zeros(0, int)
        row_kind = np.zeros(m, np.int8)  # 0 dropped zero row, 1 kept zero, 2 nonneg, 3 soc
        row_kind[zero_rows] = 1
        lz = np.asarray(lift.zero_rows, np.int64)
        row_kind[zero_rows[lz]] = 0
        row_kind[nonneg_rows] = 2
        row_kind[soc_rows] = 3
        row_pad = np.full(m, -1, np.int64)
        row_pad[soc_rows] = pad_pos
        # --- column classes: 0 lifted Z, 1 coefficient, 2 other ------------------------------
        ctype = np.full(n, 2, np.int8)
        ctype[zcols.ravel()] = 0
        ctype[rcols] = 1
        zf = np.full(n, -1, np.int64)
        zi = np.full(n, -1, np.int64)
        zf[zcols.ravel()] = np.repeat(np.arange(Fz), nz)
        zi[zcols.ravel()] = np.tile(np.arange(nz), Fz)
        coo = A.tocoo()
        r_, c_, v_ = coo.row.astype(np.int64), coo.col.astype(np.int64), coo.data
        keep = row_kind[r_] != 0
        r_, c_, v_ = r_[keep], c_[keep], v_[keep]
        kind = row_kind[r_]
        in_soc = kind == 3
        cone_r = np.where(in_soc, row_pad[r_] // D, -1)
        if np.any(in_soc & (ctype[c_] == 1)):
            raise StructureError("a cone row uses the coefficients directly")
        # "other" columns: private when used by exactly one cone and by no equality
        oth_soc = in_soc & (ctype[c_] == 2)
        cmin, cmax = _group_span(n, c_[oth_soc], cone_r[oth_soc])
        in_eq = np.zeros(n, bool)
        in_eq[c_[kind == 1]] = True
        priv = (ctype == 2) & (cmax >= 0) & (cmin == cmax) & ~in_eq
        xloc = (ctype == 2) & ~priv & (cmax >= 0)
        xglob = (ctype == 2) & ~priv & (cmax < 0)
        self.priv_cols = np.flatnonzero(priv)
        self.xloc_cols = np.flatnonzero(xloc)
        self.xglob_cols = np.flatnonzero(xglob)
        nt, nxl, nxg = self.priv_cols.size, self.xloc_cols.size, self.xglob_cols.size
        ng = nr + nxl + nxg
        ny = nz + nxl
        gpos = np.full(n, -1, np.int64)
        gpos[rcols] = np.arange(nr)
        gpos[self.xloc_cols] = nr + np.arange(nxl)
        gpos[self.xglob_cols] = nr + nxl + np.arange(nxg)
        tpos = np.full(n, -1, np.int64)
        tpos[self.priv_cols] = np.arange(nt)
        ypos = np.full(n, -1, np.int64)
        ypos[self.xloc_cols] = nz + np.arange(nxl)
        # --- line of every cone, private variable of every cone -----------------------------
        sz = in_soc & (ctype[c_] == 0)
        fmin, fmax = _group_span(L, cone_r[sz], zf[c_[sz]])
        if np.any((fmax >= 0) & (fmin != fmax)):
            raise StructureError("a cone couples two lines")
        fk = np.where(fmax >= 0, fmax, 0)
        spv = in_soc & priv[c_]
        pmin, pmax = _group_span(L, cone_r[spv], tpos[c_[spv]])
        if np.any((pmax >= 0) & (pmin != pmax)):
            raise StructureError("a cone has two private variables")
        pk = pmax
        # --- padded cone data -----------------------------------------------------------------
        Gy = np.zeros(L * D * ny)
        E = np.zeros(L * D)
        pr = row_pad[r_]
        t0 = sz
        np.add.at(Gy, pr[t0] * ny + zi[c_[t0]], v_[t0])
        tx = in_soc & xloc[c_]
        np.add.at(Gy, pr[tx] * ny + ypos[c_[tx]], v_[tx])
        np.add.at(E, pr[spv], v_[spv])
        h = np.zeros(L * D)
        h[row_pad[soc_rows]] = hvec[soc_rows]
        # cones sorted by dimension, then line (runs of one dimension in the compiled loops; measured:
        # the same speed as sorted by line alone)
        dims = np.concatenate([np.full(L_, D_, np.int64) for D_, o, L_ in soc]) if soc else np.zeros(0, np.int64)
        order = np.lexsort((fk, dims))
        # the assembled row of every padded cone row (-1: padding), for mapping the dual back
        rowmap = np.full(L * D, -1, np.int64)
        rowmap[pad_pos] = soc_rows
        self.soc_row = rowmap.reshape(L, D)[order]
        self.dim = np.ascontiguousarray(dims[order])
        self.Gy = Gy.reshape(L, D, ny)[order]
        self.E = E.reshape(L, D)[order]
        self.h = h.reshape(L, D)[order]
        fk, pk = fk[order], pk[order]
        self.f = fk
        self.has_t = pk >= 0
        self.tidx = np.ascontiguousarray(pk, dtype=np.int64)   # private variable of each cone, -1 none
        self.cone_of_t = np.empty(nt, np.int64)
        self.cone_of_t[pk[self.has_t]] = np.flatnonzero(self.has_t)
        if nt and np.any(np.bincount(pk[self.has_t], minlength=nt) != 1):
            raise StructureError("a private variable is not in exactly one cone")

        # --- nonnegative rows and kept equalities: dense in x_g (Z substituted), sparse in t -----
        def dense_rows(rows):
            Gg = np.zeros((rows.size, ng))
            if not rows.size:
                return Gg, np.zeros((0, nt))
            sub = A[rows].tocoo()
            cc, rr, vv = sub.col.astype(np.int64), sub.row.astype(np.int64), sub.data
            t1 = (ctype[cc] == 1) | ((ctype[cc] == 2) & ~priv[cc])
            np.add.at(Gg, (rr[t1], gpos[cc[t1]]), vv[t1])
            t0_ = ctype[cc] == 0
            if np.any(t0_):
                np.add.at(Gg[:, :nr], rr[t0_], vv[t0_][:, None] * Bs[zf[cc[t0_]], zi[cc[t0_]], :])
            tp = priv[cc]
            Gt = np.zeros((rows.size, nt))
            np.add.at(Gt, (rr[tp], tpos[cc[tp]]), vv[tp])
            return Gg, Gt

        Gg, Gt = dense_rows(nonneg_rows)
        coup = np.any(Gt != 0, axis=1)
        if np.count_nonzero(coup) > 64:
            raise StructureError("too many rows coupling private variables")
        self.Gpl, self.hpl = Gg[~coup], hvec[nonneg_rows[~coup]]
        self.pl_rows, self.cp_rows = nonneg_rows[~coup], nonneg_rows[coup]
        self.Gcg, self.Gct, self.hcp = Gg[coup], Gt[coup], hvec[nonneg_rows[coup]]
        eq = zero_rows[row_kind[zero_rows] == 1]
        Ae, At = dense_rows(eq)
        if np.any(At != 0):
            raise StructureError("an equality uses a private variable")
        self.Ae, self.be = Ae, hvec[eq]
        self.eq_rows, self.lift_rows = eq, zero_rows[lz]
        # --- objective --------------------------------------------------------------------------
        qv = np.asarray(q, float)
        cg = np.zeros(ng)
        cg[:nr] = qv[rcols] + np.einsum("fi,fij->j", qv[zcols], Bs)
        og = np.concatenate([self.xloc_cols, self.xglob_cols])
        cg[gpos[og]] += qv[og]
        ct = qv[self.priv_cols].copy()
        # --- orthonormal coordinates of the coefficients: with B = U S V' (all lines stacked),
        # r = S V' rho makes the lifting map orthonormal; in the raw coefficients the Newton matrix
        # inherits the conditioning of the polynomial basis (1e8-1e10).
        U, sv, Vt = np.linalg.svd(Bs.reshape(Fz * nz, nr), full_matrices=False)
        sv = np.maximum(sv, 1e-12 * sv[0])
        Tr = Vt.T / sv[None, :]
        Bo = (Bs.reshape(Fz * nz, nr) @ Tr).reshape(Fz, nz, nr)
        for name in ("Gpl", "Gcg", "Ae"):
            G_ = getattr(self, name)
            if G_.shape[0]:
                G_[:, :nr] = G_[:, :nr] @ Tr
        cg[:nr] = Tr.T @ cg[:nr]
        self.Tr, self.Bo = Tr, Bo
        self.B = Bo.copy()
        self.cg, self.ct = cg, ct
        self.n, self.m, self.F, self.L, self.D = n, m, Fz, L, D
        self.nr, self.nz, self.nxl, self.nxg, self.nt, self.ng, self.ny = nr, nz, nxl, nxg, nt, ng, ny
        self.rcols, self.zcols = rcols, zcols
        self.n_deg = L + self.Gpl.shape[0] + self.Gcg.shape[0]
        self._equilibrate()

    def _equilibrate(self, passes: int = EQUIL_PASSES) -> None:
        """Ruiz equilibration (rows of one cone scaled together, so the cone is kept): rows and
        columns towards unit infinity norm. ``x = colg * x_scaled``, ``t = colt * t_scaled``."""
        nr, nz, nxl = self.nr, self.nz, self.nxl
        colg = np.ones(self.ng)
        colt = np.ones(self.nt)
        # cumulative row scales (a scaled row r G, r h has the dual z / r)
        rowc = np.ones(self.L)
        rowb = {"pl": np.ones(self.Gpl.shape[0]), "cp": np.ones(self.Gcg.shape[0]), "eq": np.ones(self.Ae.shape[0])}
        for _ in range(passes):
            # row norms: cone rows in the coefficients through B (per line: max over lifting)
            bmax = np.abs(self.B).max(axis=2)                               # (F, nz)
            Gz = np.abs(self.Gy[:, :, :nz])
            rn = (Gz * bmax[self.f][:, None, :]).reshape(self.L, -1).max(axis=1)
            if nxl:
                rn = np.maximum(rn, np.abs(self.Gy[:, :, nz:]).reshape(self.L, -1).max(axis=1))
            rn = np.maximum(rn, np.abs(self.E).max(axis=1))
            rs = 1.0 / np.sqrt(np.where(rn > 0, rn, 1.0))
            blocks = {}
            for key, G_, Gt_ in (("pl", self.Gpl, None), ("cp", self.Gcg, self.Gct), ("eq", self.Ae, None)):
                r = np.abs(G_).max(axis=1) if G_.shape[0] else np.zeros(0)
                if Gt_ is not None and Gt_.shape[0]:
                    r = np.maximum(r, np.abs(Gt_).max(axis=1))
                blocks[key] = 1.0 / np.sqrt(np.where(r > 0, r, 1.0))
            # column norms after the row scaling
            cmax = np.zeros(self.ng)
            wz = (Gz * rs[:, None, None]).max(axis=1)                       # (L, nz)
            wf = np.zeros((self.F, nz))
            np.maximum.at(wf, self.f, wz)
            cmax[:nr] = (np.abs(self.B) * wf[:, :, None]).max(axis=(0, 1))
            if nxl:
                cmax[nr:nr + nxl] = (np.abs(self.Gy[:, :, nz:]) * rs[:, None, None]).max(axis=(0, 1))
            cmt = np.zeros(self.nt)
            if self.nt:
                cmt = (np.abs(self.E) * rs[:, None]).max(axis=1)[self.cone_of_t]
            for key, G_, Gt_ in (("pl", self.Gpl, None), ("cp", self.Gcg, self.Gct), ("eq", self.Ae, None)):
                if G_.shape[0]:
                    cmax = np.maximum(cmax, (np.abs(G_) * blocks[key][:, None]).max(axis=0))
                    if Gt_ is not None:
                        cmt = np.maximum(cmt, (np.abs(Gt_) * blocks[key][:, None]).max(axis=0))
            cs = 1.0 / np.sqrt(np.where(cmax > 0, cmax, 1.0))
            cst = 1.0 / np.sqrt(np.where(cmt > 0, cmt, 1.0))
            # apply
            self.Gy *= rs[:, None, None]
            self.E *= rs[:, None]
            self.h *= rs[:, None]
            self.Gpl *= blocks["pl"][:, None]
            self.hpl *= blocks["pl"]
            self.Gcg *= blocks["cp"][:, None]
            self.Gct *= blocks["cp"][:, None]
            self.hcp *= blocks["cp"]
            self.Ae *= blocks["eq"][:, None]
            self.be *= blocks["eq"]
            self.B *= cs[None, None, :nr]
            if nxl:
                self.Gy[:, :, nz:] *= cs[None, None, nr:nr + nxl]
            if self.nt:
                self.E[self.cone_of_t] *= cst[:, None]
            for G_ in (self.Gpl, self.Gcg, self.Ae):
                G_ *= cs[None, :]
            self.Gct *= cst[None, :]
            self.cg *= cs
            self.ct *= cst
            colg *= cs
            colt *= cst
            rowc *= rs
            for key in rowb:
                rowb[key] *= blocks[key]
        self.colg, self.colt = colg, colt
        self.rowc, self.rowb = rowc, rowb
        self.Bflat = self.B.reshape(self.F * nz, nr)
        # the cone rows per cone with the private column last, (L, D, ny + 1), and the right-hand
        # side component-major (D, L): the layouts of the compiled loops
        self.hT = np.ascontiguousarray(self.h.T)
        self.GE = np.ascontiguousarray(np.concatenate([self.Gy, self.E[:, :, None]], axis=2))
        del self.Gy, self.E, self.h
        self.f_t = np.ascontiguousarray(self.f[self.cone_of_t])                # line of every private variable

    # --- maps between x = (xg, t) and the rows -------------------------------------------------
    def local(self, xg):
        """Local vectors ``y_f = [B_f r, x_loc]`` of every line, flattened ``(F ny,)``."""
        y = np.empty((self.F, self.ny))
        y[:, :self.nz] = (self.Bflat @ xg[:self.nr]).reshape(self.F, self.nz)
        y[:, self.nz:] = xg[self.nr:self.nr + self.nxl]
        return y.ravel()

    def G(self, xg, t):
        """Row values ``G x``: ``(soc (D, L), plain, coupling)``."""
        y = self.local(xg).reshape(self.F, self.ny)
        soc = ck.cone_rows_apply(self.GE, self.dim, self.f, y, self.tidx, np.asarray(t, float))
        return soc, self.Gpl @ xg, self.Gcg @ xg + self.Gct @ t

    def GT(self, zs, zpl, zcp):
        """``G' z`` as ``(gx, gt)``."""
        gy, gt = ck.cone_rows_transpose(self.GE, self.dim, self.f, zs, self.tidx, self.F, self.nt)
        gx = self.Gpl.T @ zpl + self.Gcg.T @ zcp
        gx[:self.nr] += self.Bflat.T @ gy[:, :self.nz].ravel()
        gx[self.nr:self.nr + self.nxl] += gy[:, self.nz:].sum(axis=0)
        gt += self.Gct.T @ zcp
        return gx, gt


_WORKER = (None, None)   # (process id, executor)


def _worker():
    """One background thread for work that overlaps a compiled loop, created on first use in
    each process (a process forked from one that had it inherits the executor but not its thread:
    it makes its own)."""
    global _WORKER
    pid, ex = _WORKER
    if ex is None or pid != os.getpid():
        from concurrent.futures import ThreadPoolExecutor

        ex = ThreadPoolExecutor(max_workers=1, thread_name_prefix="hddlib-lifted-ipm")
        _WORKER = (os.getpid(), ex)
    return ex


#: Rows whose weight in the normal matrix exceeds this multiple of the median weight are kept in
#: augmented form (see :class:`_KKT`); at most :data:`AUG_MAX_CONES` cones and
#: :data:`AUG_MAX_ROWS` orthant rows, the heaviest first.
AUG_RATIO: float = 1e6
AUG_MAX_CONES: int = 48
AUG_MAX_ROWS: int = 96


class _KKT:
    """The reduced Newton system at one scaling ``W`` (``(beta, w)`` of the cones, ``d`` of the
    plain and coupling rows of the orthant).

    Most rows enter the dense matrix as normal equations, ``G' W^{-2} G``. Near the optimum the
    weights of the active rows grow like ``1/mu`` while those of the inactive ones shrink like
    ``mu``: a normal matrix of both loses, to the rounding of its largest entries, every direction
    that only inactive rows determine (seen: the dual residual stuck at 1e-4 and an objective
    0.7 % above the optimum). The heaviest rows (cones without a private variable, plain orthant
    rows) are therefore kept in augmented form, ``[H, G_a'; G_a, -W_a^2]``, whose entries stay of
    the size of the data.
    """

    def __init__(self, R: _Reduced, beta, w, dpl, dcp):
        self.R, self.beta, self.w, self.dpl, self.dcp = R, beta, w, dpl, dcp
        nz, nr, nxl, D = R.nz, R.nr, R.nxl, R.D
        # --- the heaviest rows, kept in augmented form ------------------------------------------
        wc = ck.cone_weights(beta, w, R.GE, R.dim, R.has_t)
        wp = np.einsum("ij,ij->i", R.Gpl, R.Gpl) / dpl ** 2
        allw = np.concatenate([wc[wc > 0], wp])
        ref = float(np.median(allw)) if allw.size else 0.0
        ac = np.flatnonzero(wc > AUG_RATIO * ref) if ref > 0 else np.zeros(0, int)
        ap = np.flatnonzero(wp > AUG_RATIO * ref) if ref > 0 else np.zeros(0, int)
        if ac.size > AUG_MAX_CONES:
            ac = ac[np.argsort(-wc[ac])[:AUG_MAX_CONES]]
        if ap.size > AUG_MAX_ROWS:
            ap = ap[np.argsort(-wp[ap])[:AUG_MAX_ROWS]]
        self.ac, self.ap = np.sort(ac), np.sort(ap)
        skip = np.zeros(R.L, np.bool_)
        skip[self.ac] = True
        wpl = 1.0 / dpl ** 2
        wpl[self.ap] = 0.0
        self.wpl = wpl
        nc, ne = R.Gcg.shape[0], R.Ae.shape[0]
        na_c, na_p = self.ac.size * D, self.ap.size
        o_e, o_c = R.ng, R.ng + ne
        o_a = o_c + nc
        o_p = o_a + na_c
        self.ne, self.nc, self.o = ne, nc, (o_e, o_c, o_a, o_p)
        # Two independent pieces at once: the worker thread forms Gpl' diag(wpl) Gpl and the blocks
        # of K that do not depend on the cone rows' normal matrix, while this thread forms that
        # matrix (a compiled loop that releases the GIL). The arithmetic is the same as in sequence.
        fut = _worker().submit(self._outer_blocks, o_p + na_p)
        # the scaled rows W_c^{-1} [G_c, e_c], t_c eliminated, summed per line
        Sf, qtt, qyt = ck.line_gram(beta, w, R.GE, R.dim, R.has_t, R.f, skip, R.F)   # (F, ny, ny)
        ti = R.cone_of_t
        self.qtt, self.qyt = qtt[ti], np.ascontiguousarray(qyt[:, ti])
        H = np.zeros((R.ng, R.ng))
        SB = np.matmul(Sf[:, :nz, :nz], R.B).reshape(R.F * nz, nr)
        H[:nr, :nr] = R.Bflat.T @ SB
        if nxl:
            cross = R.Bflat.T @ Sf[:, :nz, nz:].reshape(R.F * nz, nxl)
            H[:nr, nr:nr + nxl] = cross
            H[nr:nr + nxl, :nr] = cross.T
            H[nr:nr + nxl, nr:nr + nxl] = Sf[:, nz:, nz:].sum(axis=0)
        if nc:
            C12 = R.Gcg.T - self._Hgt_Dinv(R.Gct.T)
            C22 = -np.diag(dcp ** 2) - (R.Gct / self.qtt[None, :]) @ R.Gct.T
        K, Hp = fut.result()
        if Hp is not None:
            H += Hp
        K[:R.ng, :R.ng] = H
        if nc:
            K[:R.ng, o_c:o_a] = C12
            K[o_c:o_a, :R.ng] = C12.T
            K[o_c:o_a, o_c:o_a] = C22
        # a tiny static regularisation keeps the factorisation defined when a direction is not
        # determined (as in Clarabel); iterative refinement removes its effect on the solution
        K[np.arange(R.ng), np.arange(R.ng)] += 1e-13 * max(1.0, float(np.max(np.abs(np.diag(H)))))
        self.lu = sla.lu_factor(K, check_finite=False)

    def _outer_blocks(self, N):
        """``K (N, N)`` with the blocks that do not involve the cone rows' normal matrix (the
        equalities, the augmented cones with their ``-W_c^2`` blocks, the augmented orthant rows),
        and ``Gpl' diag(wpl) Gpl`` (the upper triangle by BLAS syrk, mirrored; ``None`` without
        plain rows)."""
        R, beta, w, D = self.R, self.beta, self.w, self.R.D
        o_e, o_c, o_a, o_p = self.o
        Hp = None
        if R.Gpl.shape[0]:
            Hp = blas.dsyrk(1.0, (R.Gpl * np.sqrt(self.wpl)[:, None]).T, trans=0)   # (F-ordered view: no copy)
            Hp = np.triu(Hp) + np.triu(Hp, 1).T
        K = np.zeros((N, N))
        if self.ne:
            K[:R.ng, o_e:o_c] = R.Ae.T
            K[o_e:o_c, :R.ng] = R.Ae
        if self.ac.size:
            Ga = self._cone_rows(self.ac)                                   # (na_c, ng)
            K[:R.ng, o_a:o_p] = Ga.T
            K[o_a:o_p, :R.ng] = Ga
            ba, wa = beta[self.ac], w[:, self.ac]
            for k in range(D):  # the D x D blocks W_c^2, column by column
                ek = np.zeros((D, self.ac.size))
                ek[k] = 1.0
                col = ck.apply_w2(ba, wa, ek, R.dim[self.ac], False)        # (D, n_ac)
                pad = R.dim[self.ac] <= k    # a padding row: W^2 acts on it as beta^2 (w is 0 there)
                col[k, pad] = ba[pad] ** 2
                rows_ = o_a + np.arange(self.ac.size)[:, None] * D + np.arange(D)[None, :]
                K[rows_, (o_a + np.arange(self.ac.size) * D + k)[:, None]] = -col.T
        if self.ap.size:
            K[:R.ng, o_p:] = R.Gpl[self.ap].T
            K[o_p:, :R.ng] = R.Gpl[self.ap]
            K[o_p + np.arange(self.ap.size), o_p + np.arange(self.ap.size)] = -self.dpl[self.ap] ** 2
        return K, Hp

    def _cone_rows(self, cones):
        """The rows ``G`` of the given cones in ``x_g``: ``(len(cones) * D, ng)`` (cone-major)."""
        R = self.R
        G_ = np.zeros((cones.size, R.D, R.ng))
        G_[:, :, :R.nr] = np.matmul(R.GE[cones, :, :R.nz], R.B[R.f[cones]])
        G_[:, :, R.nr:R.nr + R.nxl] = R.GE[cones, :, R.nz:R.ny]
        return G_.reshape(cones.size * R.D, R.ng)

    def _t_to_xg(self, X):
        """``sum_t qyt_t X_t`` per line mapped onto ``x_g``, for ``X (nt,)`` or ``(nt, k)``."""
        R = self.R
        if X.ndim == 1:
            gy = ck.private_to_lines(self.qyt, X, R.f_t, R.F)               # (F, ny)
            out = np.zeros(R.ng)
            out[:R.nr] = R.Bflat.T @ gy[:, :R.nz].ravel()
            out[R.nr:R.nr + R.nxl] = gy[:, R.nz:].sum(axis=0)
            return out
        return np.stack([self._t_to_xg(X[:, j]) for j in range(X.shape[1])], axis=1).reshape(R.ng, -1)

    def _Hgt_Dinv(self, V):
        """``H_gt D_t^{-1} V`` for ``V (nt, k)``: ``(ng, k)``."""
        return self._t_to_xg(V / self.qtt[:, None])

    def solve(self, bxg, bxt, by, bz):
        """Solve ``[0 A' G'; A 0 0; G 0 -W'W] [dx; dy; dz] = [bx; by; bz]`` (``bz = (soc, pl, cp)``)."""
        R, beta, w = self.R, self.beta, self.w
        w2bz = ck.apply_w2(beta, w, bz[0], R.dim, True)
        w2bz[:, self.ac] = 0.0
        gx, gt = R.GT(w2bz, bz[1] * self.wpl, np.zeros(self.nc))
        rg = bxg + gx
        rt = bxt + gt
        rtq = rt / self.qtt if R.nt else rt
        if R.nt:  # H_gt D^-1 rt
            rg = rg - self._t_to_xg(rtq)
        parts = [rg]
        if self.ne:
            parts.append(by)
        if self.nc:
            parts.append(bz[2] - R.Gct @ rtq)
        parts.append(bz[0][:, self.ac].T.ravel())
        parts.append(bz[1][self.ap])
        sol = sla.lu_solve(self.lu, np.concatenate(parts), check_finite=False)
        o_e, o_c, o_a, o_p = self.o
        dxg = sol[:R.ng]
        dy = sol[o_e:o_c]
        dzc = sol[o_c:o_a]
        if R.nt:
            y = R.local(dxg).reshape(R.F, R.ny)
            t_rhs = rt - np.einsum("yl,ly->l", self.qyt, y[R.f_t])
            if self.nc:
                t_rhs -= R.Gct.T @ dzc
            dt = t_rhs / self.qtt
        else:
            dt = np.zeros(0)
        Gs, Gpl, Gcp = R.G(dxg, dt)
        dzs = ck.apply_w2(beta, w, Gs - bz[0], R.dim, True)
        dzs[:, self.ac] = sol[o_a:o_p].reshape(self.ac.size, R.D).T
        dzp = (Gpl - bz[1]) / self.dpl ** 2
        dzp[self.ap] = sol[o_p:]
        return dxg, dt, dy, (dzs, dzp, dzc)

    def residual(self, sol, rhs):
        """``rhs - KKT sol`` (for iterative refinement)."""
        R = self.R
        dxg, dt, dy, dz = sol
        bxg, bxt, by, bz = rhs
        fut = _worker().submit(R.GT, *dz)   # G' dz beside G dx (independent compiled loops)
        Gs, Gpl, Gcp = R.G(dxg, dt)
        gx, gt = fut.result()
        return (bxg - R.Ae.T @ dy - gx, bxt - gt, by - R.Ae @ dxg,
                (bz[0] - Gs + ck.apply_w2(self.beta, self.w, dz[0], R.dim, False), bz[1] - Gpl + self.dpl ** 2 * dz[1],
                 bz[2] - Gcp + self.dcp ** 2 * dz[2]))


def _flat_max(r) -> float:
    a, b, c, (d, e, f) = r
    return max([float(np.max(np.abs(v))) for v in (a, b, c, d, e, f) if v.size] or [0.0])


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], (a[3][0] + b[3][0], a[3][1] + b[3][1], a[3][2] + b[3][2]))


def _solve_refined(kkt: _KKT, rhs, steps: int = 3, rtol: float = 1e-12):
    """Solve, then refine on the full KKT residual while it shrinks (at most ``steps`` times)."""
    sol = kkt.solve(*rhs)
    if steps <= 0:
        return sol
    r0 = max(_flat_max(rhs), 1e-300)
    res = kkt.residual(sol, rhs)
    nr = _flat_max(res)
    for _ in range(steps):
        if nr <= rtol * r0:
            break
        cand = _add(sol, kkt.solve(*res))
        res_c = kkt.residual(cand, rhs)
        nc = _flat_max(res_c)
        if not nc < 0.5 * nr:
            if nc < nr:
                sol = cand
            break
        sol, res, nr = cand, res_c, nc
    if _TRACE:
        print(f"      kkt residual {nr / r0:.1e} of {r0:.1e}")
    return sol


def _max_step(u, du, dim) -> float:
    a = float(ck.max_step(u[0], du[0], dim))
    for v, dv in ((u[1], du[1]), (u[2], du[2])):
        neg = dv < 0
        if np.any(neg):
            a = min(a, float(np.min(-v[neg] / dv[neg])))
    return a


def _inner(u, v) -> float:
    """``u'v`` of two (cones, plain, coupling) triples."""
    return float(np.sum(u[0] * v[0]) + u[1] @ v[1] + u[2] @ v[2])


def _plus_e(u, a, e):
    """``u + a e`` for a triple (``e``: the identity of the cones, ones on the orthant)."""
    return [u[0] + a * e, u[1] + a, u[2] + a]


def _interior(u, dim) -> bool:
    return bool(ck.interior(u[0], dim)) and bool(np.all(u[1] > 0)) and bool(np.all(u[2] > 0))


def _newton_step(kkt: _KKT, scal, rp, rd, rc, refine: int):
    """One Newton direction for the complementarity target ``rc`` (CVXOPT ``coneqp``, Eqs. 5-7):
    ``bz = -r_p - W (lam \\ rc)``, then ``ds = W (lam \\ rc - W dz)``."""
    beta, w, lam, dpl, dcp, lpl, lcp = scal
    dim = kkt.R.dim
    ld = (ck.jordan_div(lam, rc[0], dim), rc[1] / lpl, rc[2] / lcp)
    bz = (-rp[0] - ck.apply_w(beta, w, ld[0], dim, False), -rp[1] - dpl * ld[1], -rp[2] - dcp * ld[2])
    dxg, dt, dy, dz = _solve_refined(kkt, (-rd[0], -rd[1], -rd[2], bz), refine)
    ds = (ck.apply_w(beta, w, ld[0] - ck.apply_w(beta, w, dz[0], dim, False), dim, False),
          dpl * (ld[1] - dpl * dz[1]),
          dcp * (ld[2] - dcp * dz[2]))
    return dxg, dt, dy, dz, ds


# ----------------------------------------------------------------------------------------------
@one_blas_thread
def solve_lifted(q, A, b, spec, lift: Lifting, scale, tol: float = 1e-7, max_iter: int = 80,
                 return_dual: bool = False):
    """Solve ``min q'x s.t. b - A x in K`` (the program assembled by
    :class:`~hddlib.datadriven.conic.ConicProgram`, in its
    scaled variables) for a program with the lifted structure of ``lift``.

    Returns ``(x, status, iterations, objective, seconds, setup_seconds)`` like Clarabel's call;
    ``status`` is ``"Solved"`` or the reason for handing the program back (``"MaxIterations"``,
    ``"InsufficientProgress"``, ``"NumericalError (...)"``). Raises :class:`StructureError` when the
    program does not have the structure.

    Stopping rule (Clarabel's, with infinity norms on the equilibrated program): primal residual
    ``<= tol max(1, |h| + |x| + |s|)``, dual residual ``<= tol max(1, |c| + |x| + |z|)``, and the
    duality gap ``|pobj - dobj|`` and the complementarity ``s'z`` each ``<= tol`` or ``<= tol
    min(|pobj|, |dobj|)``.

    Runs with one BLAS thread (``hddlib.datadriven._blas``: faster at this size, and the same
    iterates whatever the thread setting).

    ``return_dual=True`` appends the dual ``z`` of the assembled program (one entry per row of
    ``A``, Clarabel's convention: ``q + A' z = 0``, ``z`` in the dual cone) to the returned tuple:
    the last iterate's duals mapped back through the equilibration, the padding and the ordering
    of the cones; the duals of the dropped lifting rows are recovered from the dual residual on
    the lifted columns (a sparse solve). ``None`` when the method failed numerically.
    """
    res = _solve_lifted(q, A, b, spec, lift, scale, tol, max_iter)
    return res if return_dual else res[:6]


def _dual_back(R: _Reduced, q, A, z, y):
    """The dual of the assembled program from the reduced program's ``(z, y)`` (see
    :func:`solve_lifted`)."""
    import scipy.sparse.linalg as spla

    zf = np.zeros(R.m)
    zs = z[0].T * R.rowc[:, None]                 # (L, D): the dual of a scaled row r g is r z
    m_ = R.soc_row >= 0
    zf[R.soc_row[m_]] = zs[m_]
    zf[R.pl_rows] = z[1] * R.rowb["pl"]
    zf[R.cp_rows] = z[2] * R.rowb["cp"]
    zf[R.eq_rows] = y * R.rowb["eq"]
    if R.lift_rows.size:
        A = sp.csc_matrix(A)
        zc = R.zcols.ravel()
        r0 = np.asarray(q, float) + A.T @ zf
        Al = sp.csc_matrix(A[R.lift_rows][:, zc])
        if Al.shape[0] == Al.shape[1]:
            yl = spla.spsolve(Al.T.tocsc(), -r0[zc])
        else:
            yl = spla.lsqr(Al.T, -r0[zc], atol=1e-14, btol=1e-14)[0]
        zf[R.lift_rows] = np.where(np.isfinite(yl), yl, 0.0)
    return zf


def _solve_lifted(q, A, b, spec, lift: Lifting, scale, tol: float, max_iter: int):
    t0 = time.perf_counter()
    R = _Reduced(q, A, b, spec, lift, np.asarray(scale, float))
    t_setup = time.perf_counter() - t0
    L, D = R.L, R.D
    h, hpl, hcp, be = R.hT, R.hpl, R.hcp, R.be
    cg, ct = R.cg, R.ct
    e = np.zeros((D, L))
    e[0] = 1.0

    def amax(v):
        return float(np.max(np.abs(v), initial=0.0))

    nrm_h = max(amax(h), amax(hpl), amax(hcp), amax(be))
    nrm_c = max(amax(cg), amax(ct))
    it = 0
    status = "MaxIterations"
    try:
        # --- starting point: CVXOPT's least-squares primal and dual points, moved into the cones
        k0 = _KKT(R, np.ones(L), e.copy(), np.ones(hpl.size), np.ones(hcp.size))
        p = _solve_refined(k0, (np.zeros(R.ng), np.zeros(R.nt), be, (h, hpl, hcp)), 1)
        xg, t = p[0], p[1]
        s = [-p[3][0], -p[3][1], -p[3][2]]
        d = _solve_refined(k0, (-cg, -ct, np.zeros_like(be), (np.zeros_like(h), np.zeros_like(hpl),
                                                                 np.zeros_like(hcp))), 1)
        y = d[2]
        z = [d[3][0], d[3][1], d[3][2]]

        # Mehrotra's LP rule with the smallest eigenvalue lambda_min = u_0 - ||u_1|| of each cone
        def lmin(u):
            return float(min(ck.lambda_min(u[0], R.dim), np.min(u[1], initial=np.inf),
                             np.min(u[2], initial=np.inf)))

        def e_dot(u):
            return float(np.sum(u[0][0]) + np.sum(u[1]) + np.sum(u[2]))

        s = _plus_e(s, max(-1.5 * lmin(s), 0.0), e)
        z = _plus_e(z, max(-1.5 * lmin(z), 0.0), e)
        sz = _inner(s, z)
        s, z = _plus_e(s, 0.5 * sz / max(e_dot(z), 1e-300), e), _plus_e(z, 0.5 * sz / max(e_dot(s), 1e-300), e)
        gap0 = None
        for it in range(1, max_iter + 1):
            fut = _worker().submit(R.GT, *z)   # G' z beside G x (independent compiled loops)
            Gs, Gpl, Gcp = R.G(xg, t)
            rp = (Gs + s[0] - h, Gpl + s[1] - hpl, Gcp + s[2] - hcp)
            gx, gt = fut.result()
            rd = (cg + R.Ae.T @ y + gx, ct + gt, R.Ae @ xg - be)
            gap = _inner(s, z)
            gap0 = gap if gap0 is None else gap0
            pobj = float(cg @ xg + ct @ t)
            dobj = float(-np.sum(h * z[0]) - hpl @ z[1] - hcp @ z[2] - be @ y)
            nx = max(amax(xg), amax(t))
            ns = max(amax(v) for v in s)
            nzz = max(max(amax(v) for v in z), amax(y))
            pres = max(amax(rp[0]), amax(rp[1]), amax(rp[2]), amax(rd[2]))
            dres = max(amax(rd[0]), amax(rd[1]))
            gtol = max(tol, tol * min(abs(pobj), abs(dobj)))
            ptol, dtol = tol * max(1.0, nrm_h + nx + ns), tol * max(1.0, nrm_c + nx + nzz)
            if _TRACE:
                print(f"{it:3d} pobj {pobj:+.7e} dobj {dobj:+.7e} gap {gap:.1e} pres {pres:.1e}/{ptol:.1e} "
                      f"dres {dres:.1e}/{dtol:.1e}")
            if pres <= ptol and dres <= dtol and abs(pobj - dobj) <= gtol and gap <= gtol:
                status = "Solved"
                break
            beta, w, lam, inside = ck.nt_scaling(s[0], z[0], R.dim)
            if not inside:
                raise FloatingPointError("an iterate left the cone")
            dpl, dcp = np.sqrt(s[1] / z[1]), np.sqrt(s[2] / z[2])
            scal = (beta, w, lam, dpl, dcp, np.sqrt(s[1] * z[1]), np.sqrt(s[2] * z[2]))
            kkt = _KKT(R, beta, w, dpl, dcp)
            mu = gap / R.n_deg
            # refinement once the iterates approach the boundary (before, the reduced solve is
            # accurate to far better than the step needs)
            refine = 3 if gap < REFINE_GAP * gap0 else 0
            lsq = ck.jordan_prod(lam, lam, R.dim)
            lpl2, lcp2 = scal[5] ** 2, scal[6] ** 2
            dxa, dta, dya, dza, dsa = _newton_step(kkt, scal, rp, rd, (-lsq, -lpl2, -lcp2), 0)
            a_aff = min(1.0, _max_step(s, dsa, R.dim), _max_step(z, dza, R.dim))
            sig = (1.0 - a_aff) ** 3
            # combined step: -lam o lam - (W^-1 ds_a) o (W dz_a) + sigma mu e
            cor = ck.jordan_prod(ck.apply_w(beta, w, dsa[0], R.dim, True), ck.apply_w(beta, w, dza[0], R.dim, False),
                                 R.dim)
            rc = (-lsq - cor + sig * mu * e, -lpl2 - dsa[1] * dza[1] + sig * mu,
                  -lcp2 - dsa[2] * dza[2] + sig * mu)
            dxg, dt, dy, dz, ds = _newton_step(kkt, scal, rp, rd, rc, refine)
            a = min(1.0, STEP_FRAC * min(_max_step(s, ds, R.dim), _max_step(z, dz, R.dim)))
            for _ in range(40):  # rounding can put a point of the boundary outside: step back
                s_n = [s[0] + a * ds[0], s[1] + a * ds[1], s[2] + a * ds[2]]
                z_n = [z[0] + a * dz[0], z[1] + a * dz[1], z[2] + a * dz[2]]
                if _interior(s_n, R.dim) and _interior(z_n, R.dim):
                    break
                a *= 0.8
            else:
                status = "InsufficientProgress"
                break
            if _TRACE:
                print(f"      a_aff {a_aff:.3f} sigma {sig:.2e} a {a:.3f} aug {kkt.ac.size}/{kkt.ap.size}")
            xg, t, y = xg + a * dxg, t + a * dt, y + a * dy
            s, z = s_n, z_n
            if not (np.all(np.isfinite(xg)) and np.all(np.isfinite(t))):
                status = "NumericalError (non-finite iterate)"
                break
            if a < 1e-8:
                status = "InsufficientProgress"
                break
    except (FloatingPointError, np.linalg.LinAlgError, ValueError) as exc:
        if isinstance(exc, StructureError):
            raise
        return None, f"NumericalError ({exc})", it, np.nan, time.perf_counter() - t0, t_setup, None
    # back to the variables of the assembled program
    x = np.zeros(R.n)
    xg_u = xg * R.colg
    x[R.rcols] = R.Tr @ xg_u[:R.nr]
    x[R.xloc_cols] = xg_u[R.nr:R.nr + R.nxl]
    x[R.xglob_cols] = xg_u[R.nr + R.nxl:]
    x[R.priv_cols] = t * R.colt
    x[R.zcols] = R.Bo @ xg_u[:R.nr]
    t_end = time.perf_counter()
    zf = _dual_back(R, q, A, z, y)
    return x, status, it, float(np.asarray(q, float) @ x), t_end - t0, t_setup, zf
