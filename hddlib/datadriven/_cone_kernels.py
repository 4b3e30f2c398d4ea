"""Compiled loops over the second-order cones of the lifted interior-point method.

The cones of :mod:`hddlib.datadriven.lifted_ipm` are stored component-major, ``(D, L)``: ``L``
cones padded to one dimension ``D``, cone ``c`` of true dimension ``dim[c]``. Its components past
``dim[c]`` are zero in every iterate and direction (zero rows of ``G`` and ``h``, zero components of
the identity ``e``; each operation below maps zero padding to zero padding), so the loops stop at
``dim[c]`` and write zeros there. Each function is one pass over the cones: written in numpy, the
same operation takes 10-20 passes over arrays of the full padded size (measured on the SIMO1
programs of the Bagherieh chapter: those passes were two thirds of an iteration's time).

Compiled by numba on first use and cached next to this file (``cache=True``). No ``fastmath``:
the sums run in the written order, in IEEE arithmetic without contraction into fused multiply-adds,
so the results do not depend on the processor's vector instructions.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_JIT)
def nt_scaling(s, z, dim):
    """Nesterov-Todd scaling of the cone pairs ``(s, z)`` (CVXOPT's ``compute_scaling``):
    ``beta (L,)``, ``w (D, L)`` with ``w' J w = 1``, ``lam = W z = W^{-1} s``, and whether every
    pair was strictly inside its cone (if not, the other outputs are incomplete)."""
    D, L = s.shape
    beta = np.zeros(L)
    w = np.zeros((D, L))
    lam = np.zeros((D, L))
    for c in range(L):
        n = dim[c]
        ss = 0.0
        zz = 0.0
        for i in range(1, n):
            ss += s[i, c] * s[i, c]
            zz += z[i, c] * z[i, c]
        ns = math.sqrt(ss)
        nz = math.sqrt(zz)
        s0 = s[0, c]
        z0 = z[0, c]
        sjs = (s0 - ns) * (s0 + ns)
        zjz = (z0 - nz) * (z0 + nz)
        if not (sjs > 0.0 and zjz > 0.0 and s0 > 0.0 and z0 > 0.0):
            return beta, w, lam, False
        rs = math.sqrt(sjs)
        rz = math.sqrt(zjz)
        irs = 1.0 / rs
        irz = 1.0 / rz
        sb0 = s0 * irs
        zb0 = z0 * irz
        sbzb = 0.0
        for i in range(1, n):
            sbzb += s[i, c] * z[i, c]
        sbzb = sb0 * zb0 + sbzb * (irs * irz)
        gam = math.sqrt((1.0 + sbzb) / 2.0)
        i2g = 0.5 / gam
        w[0, c] = (sb0 + zb0) * i2g
        f = math.sqrt(rs * rz)
        fd = f / (sb0 + zb0 + 2.0 * gam)
        lam[0, c] = gam * f
        for i in range(1, n):
            sbi = s[i, c] * irs
            zbi = z[i, c] * irz
            w[i, c] = (sbi - zbi) * i2g
            lam[i, c] = ((gam + zb0) * sbi + (gam + sb0) * zbi) * fd
        beta[c] = math.sqrt(rs * irz)
    return beta, w, lam, True


@njit(**_JIT)
def apply_w(beta, w, v, dim, inverse):
    """``W v`` (or ``W^{-1} v``) for ``v (D, L)``: ``W = beta [[w0, w1'], [w1, I + w1 w1'/(1 +
    w0)]]``, ``W^{-1}`` the same with ``-w1`` and ``1/beta`` (CVXOPT's representation)."""
    D, L = v.shape
    out = np.zeros((D, L))
    sgn = -1.0 if inverse else 1.0
    for c in range(L):
        n = dim[c]
        b = 1.0 / beta[c] if inverse else beta[c]
        w0 = w[0, c]
        v0 = v[0, c]
        if n == 3:  # the common case, unrolled
            w1, w2, v1, v2 = w[1, c], w[2, c], v[1, c], v[2, c]
            wv = w1 * v1 + w2 * v2
            k = wv / (1.0 + w0) + sgn * v0
            out[0, c] = (w0 * v0 + sgn * wv) * b
            out[1, c] = (v1 + w1 * k) * b
            out[2, c] = (v2 + w2 * k) * b
            continue
        wv = 0.0
        for i in range(1, n):
            wv += w[i, c] * v[i, c]
        out[0, c] = (w0 * v0 + sgn * wv) * b
        k = wv / (1.0 + w0) + sgn * v0
        for i in range(1, n):
            out[i, c] = (v[i, c] + w[i, c] * k) * b
    return out


@njit(**_JIT)
def apply_w2(beta, w, v, dim, inverse):
    """``W^2 v`` (or ``W^{-2} v``) in closed form: ``W / beta = 2 n n' - J`` with ``n = sqrt((1 +
    w0)/2) (1, w1/(1 + w0))``, ``W^{-1} beta = 2 u u' - J`` with ``u = J n``."""
    D, L = v.shape
    out = np.zeros((D, L))
    for c in range(L):
        n = dim[c]
        w0 = w[0, c]
        n0 = math.sqrt((1.0 + w0) / 2.0)
        r = n0 / (1.0 + w0)
        n1n1 = 0.0
        n1v = 0.0
        for i in range(1, n):
            n1 = w[i, c] * r
            n1n1 += n1 * n1
            n1v += n1 * v[i, c]
        nn = n0 * n0 + n1n1
        nv = n0 * v[0, c] + n1v
        uv = n0 * v[0, c] - n1v
        if inverse:
            a = 4.0 * nn * uv - 2.0 * nv          # coefficient of u
            bb = -2.0 * uv                        # coefficient of n
            f = 1.0 / (beta[c] * beta[c])
        else:
            a = -2.0 * nv
            bb = 4.0 * nn * nv - 2.0 * uv
            f = beta[c] * beta[c]
        out[0, c] = (v[0, c] + (a + bb) * n0) * f
        for i in range(1, n):
            out[i, c] = (v[i, c] + (bb - a) * (w[i, c] * r)) * f
    return out


@njit(**_JIT)
def jordan_prod(u, v, dim):
    """``u o v`` (Jordan product of the second-order cone)."""
    D, L = u.shape
    out = np.zeros((D, L))
    for c in range(L):
        n = dim[c]
        acc = 0.0
        for i in range(n):
            acc += u[i, c] * v[i, c]
        out[0, c] = acc
        for i in range(1, n):
            out[i, c] = u[0, c] * v[i, c] + v[0, c] * u[i, c]
    return out


@njit(**_JIT)
def jordan_div(lam, r, dim):
    """The ``x`` with ``lam o x = r`` (``lam`` inside the cone)."""
    D, L = r.shape
    x = np.zeros((D, L))
    for c in range(L):
        n = dim[c]
        ll = 0.0
        lr = 0.0
        for i in range(1, n):
            ll += lam[i, c] * lam[i, c]
            lr += lam[i, c] * r[i, c]
        l0 = lam[0, c]
        x0 = (l0 * r[0, c] - lr) / (l0 * l0 - ll)
        x[0, c] = x0
        for i in range(1, n):
            x[i, c] = (r[i, c] - x0 * lam[i, c]) / l0
    return x


@njit(**_JIT)
def max_step(u, du, dim):
    """Largest ``a`` with ``u + a du`` in the cones (``u`` interior), ``inf`` if unbounded: the
    smallest positive root of ``a^2 A + 2 a B + C`` (``C = u' J u > 0``) and ``u0 + a du0 >= 0``."""
    D, L = u.shape
    best = np.inf
    for c in range(L):
        n = dim[c]
        a2 = du[0, c] * du[0, c]
        b2 = u[0, c] * du[0, c]
        c2 = u[0, c] * u[0, c]
        for i in range(1, n):
            a2 -= du[i, c] * du[i, c]
            b2 -= u[i, c] * du[i, c]
            c2 -= u[i, c] * u[i, c]
        disc = b2 * b2 - a2 * c2
        if a2 < 0.0 or (b2 < 0.0 and disc >= 0.0):
            sq = math.sqrt(max(disc, 0.0))
            qq = -(b2 + math.copysign(sq, b2))     # the roots are qq / A and C / qq
            r1 = qq / a2
            r2 = c2 / qq
            if r1 > 0.0 and r1 < best:
                best = r1
            if r2 > 0.0 and r2 < best:
                best = r2
        if du[0, c] < 0.0:                        # the other half of the double cone
            r0 = -u[0, c] / du[0, c]
            if r0 < best:
                best = r0
    return best


@njit(**_JIT)
def interior(u, dim):
    """Whether every cone of ``u`` holds a point strictly inside it."""
    D, L = u.shape
    for c in range(L):
        n = dim[c]
        u0 = u[0, c]
        if not u0 > 0.0:
            return False
        acc = 0.0
        for i in range(1, n):
            acc += u[i, c] * u[i, c]
        if not u0 * u0 - acc > 0.0:
            return False
    return True


@njit(**_JIT)
def lambda_min(u, dim):
    """``min_c (u0 - ||u1||)`` over the cones (``inf`` without cones)."""
    D, L = u.shape
    best = np.inf
    for c in range(L):
        acc = 0.0
        for i in range(1, dim[c]):
            acc += u[i, c] * u[i, c]
        v = u[0, c] - math.sqrt(acc)
        if v < best:
            best = v
    return best


@njit(**_JIT)
def _scaled_rows(beta, w, GE, n, c, kk, m):
    """``m[:, :kk] = W_c^{-1} GE[c, :, :kk]`` (the first ``n`` components of cone ``c``)."""
    b = 1.0 / beta[c]
    w0 = w[0, c]
    r = 1.0 / (1.0 + w0)
    if n == 3:  # the common case, unrolled
        w1, w2 = w[1, c], w[2, c]
        for k in range(kk):
            g0, g1, g2 = GE[c, 0, k], GE[c, 1, k], GE[c, 2, k]
            wv = w1 * g1 + w2 * g2
            g = wv * r - g0
            m[0, k] = (w0 * g0 - wv) * b
            m[1, k] = (g1 + w1 * g) * b
            m[2, k] = (g2 + w2 * g) * b
        return
    for k in range(kk):
        wv = 0.0
        for i in range(1, n):
            wv += w[i, c] * GE[c, i, k]
        v0 = GE[c, 0, k]
        m[0, k] = (w0 * v0 - wv) * b
        g = wv * r - v0
        for i in range(1, n):
            m[i, k] = (GE[c, i, k] + w[i, c] * g) * b


@njit(**_JIT)
def cone_weights(beta, w, GE, dim, has_t):
    """``|W_c^{-1} G_c|_F^2`` of every cone without a private variable (its weight in the normal
    matrix), 0 for the others. ``GE (L, D, ny + 1)``: the cone rows, cone-major, column ``ny`` the
    private variable's."""
    L, D, K = GE.shape
    ny = K - 1
    wc = np.zeros(L)
    m = np.zeros((D, K))
    for c in range(L):
        if has_t[c]:
            continue
        n = dim[c]
        _scaled_rows(beta, w, GE, n, c, ny, m)
        tr = 0.0
        for i in range(n):
            for j in range(ny):
                tr += m[i, j] * m[i, j]
        wc[c] = tr
    return wc


@njit(**_JIT)
def line_gram(beta, w, GE, dim, has_t, f, skip, F):
    """The normal matrix of the cone rows per line, ``S_f = sum_{c on f, not skip[c]} My_c' My_c``
    with ``My_c`` the rows ``W_c^{-1} G_c`` projected orthogonally to ``W_c^{-1} e_c`` where the cone
    has a private variable (``e_c`` its column; the Schur complement ``Q_yy - q_yt q_yt' / q_tt``
    formed instead loses its accuracy once a cone is active: both terms grow like ``1/mu`` and
    their difference stays O(1)).

    Returns ``S (F, ny, ny)``, ``qtt (L,)`` = ``|W_c^{-1} e_c|^2`` and ``qyt (ny, L)`` = the rows'
    products with it (0 for cones without a private variable; computed for skipped cones too).
    """
    L, D, K = GE.shape
    ny = K - 1
    S = np.zeros((F, ny, ny))
    qtt = np.zeros(L)
    qyt = np.zeros((ny, L))
    m = np.zeros((D, K))
    for c in range(L):
        t = has_t[c]
        if skip[c] and not t:
            continue
        n = dim[c]
        _scaled_rows(beta, w, GE, n, c, K if t else ny, m)
        if t:
            q = 0.0
            for i in range(n):
                q += m[i, ny] * m[i, ny]
            qtt[c] = q
            for j in range(ny):
                p = 0.0
                for i in range(n):
                    p += m[i, j] * m[i, ny]
                qyt[j, c] = p
                r = p / q
                for i in range(n):
                    m[i, j] -= m[i, ny] * r
            if skip[c]:
                continue
        fc = f[c]
        if n == 3:  # the common case: the three rows unrolled
            for i in range(ny):
                m0, m1, m2 = m[0, i], m[1, i], m[2, i]
                for j in range(i, ny):
                    S[fc, i, j] += m0 * m[0, j] + m1 * m[1, j] + m2 * m[2, j]
            continue
        for d in range(n):
            for i in range(ny):
                mi = m[d, i]
                for j in range(i, ny):
                    S[fc, i, j] += mi * m[d, j]
    for fc in range(F):
        for i in range(ny):
            for j in range(i + 1, ny):
                S[fc, j, i] = S[fc, i, j]
    return S, qtt, qyt


@njit(**_JIT)
def cone_rows_apply(GE, dim, f, y, tidx, t):
    """The cone rows' values ``G_c x`` (``(D, L)``): ``GE[c, :, :ny]`` on the local vector
    ``y[f[c]]`` of the cone's line, plus ``GE[c, :, ny] t[tidx[c]]`` where the cone has a private
    variable (``tidx[c] >= 0``)."""
    L, D, K = GE.shape
    ny = K - 1
    out = np.zeros((D, L))
    for c in range(L):
        fc = f[c]
        tc = tidx[c]
        tv = t[tc] if tc >= 0 else 0.0
        if dim[c] == 3 and tc < 0:  # the common case: three rows at once
            a0 = 0.0
            a1 = 0.0
            a2 = 0.0
            for j in range(ny):
                yj = y[fc, j]
                a0 += GE[c, 0, j] * yj
                a1 += GE[c, 1, j] * yj
                a2 += GE[c, 2, j] * yj
            out[0, c] = a0
            out[1, c] = a1
            out[2, c] = a2
            continue
        for d in range(dim[c]):
            acc = 0.0
            for j in range(ny):
                acc += GE[c, d, j] * y[fc, j]
            if tc >= 0:
                acc += GE[c, d, ny] * tv
            out[d, c] = acc
    return out


@njit(**_JIT)
def cone_rows_transpose(GE, dim, f, zs, tidx, F, nt):
    """``G' z`` of the cone rows: per line ``gy (F, ny)``, per private variable ``gt (nt,)``."""
    L, D, K = GE.shape
    ny = K - 1
    gy = np.zeros((F, ny))
    gt = np.zeros(nt)
    for c in range(L):
        fc = f[c]
        tc = tidx[c]
        if dim[c] == 3 and tc < 0:  # the common case: three rows at once
            z0, z1, z2 = zs[0, c], zs[1, c], zs[2, c]
            for j in range(ny):
                gy[fc, j] += GE[c, 0, j] * z0 + GE[c, 1, j] * z1 + GE[c, 2, j] * z2
            continue
        for d in range(dim[c]):
            zv = zs[d, c]
            for j in range(ny):
                gy[fc, j] += GE[c, d, j] * zv
            if tc >= 0:
                gt[tc] += GE[c, d, ny] * zv
    return gy, gt


@njit(**_JIT)
def private_to_lines(qyt, x, f_t, F):
    """``sum_{t on line f} qyt[:, t] x[t]`` per line: ``(F, ny)``."""
    ny, nt = qyt.shape
    out = np.zeros((F, ny))
    for k in range(nt):
        fk = f_t[k]
        xk = x[k]
        for j in range(ny):
            out[fk, j] += qyt[j, k] * xk
    return out
