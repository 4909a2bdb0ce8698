"""Compiled one-row kernels of :mod:`lpalfd.transfer.retarget` (numba).

A live frame evaluates the learned forward model 5-36 times for one posture of a few
joints; in numpy every evaluation is ~10 calls whose cost is per call, not per number
(0.6-1.3 ms a frame where the model is evaluated ~12 times, 80 % of it numpy's call
overhead). Here the revolute-chain basis (:func:`lpalfd.kinematics.learned.trig_features`)
and the whole Levenberg-Marquardt descent of ``Retargeter._descend`` are one compiled
call: the same steps, damping schedule, stopping rules and evaluation budget, in loops.
A pose model's frames also solve the teacher's pose IK for one target here
(:func:`pose_ik` on :func:`chain_pose_jac`, ``Arm.ik_pose``'s solver: about 8 us a
warm-started frame on the 7-joint human arm, where the batched solver took 12 ms for one
target of 3 iterations, measured at load 7).

Imported only when a :class:`~lpalfd.transfer.retarget.Retargeter` is built on a model
that is the global revolute-chain fit alone (``import lpalfd`` never imports numba);
``cache=True`` keeps the compiled code next to this file, as the alignment kernels: the
first Retargeter of an installation compiles them (14 s measured, load 5), later ones
load them (about 1 s with numba's import), both in the constructor, not in a frame.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def trig_rows(q, centre, coef, buf, out, jac):  # pragma: no cover - compiled
    """The model's output ``out[0]`` (m,) and, with ``jac``, its derivatives ``out[1 + j]``
    per joint at ``q`` (n,): the products of ``1, sin u, 1 - cos u`` per joint (the first
    joint the slowest index, as ``trig_features``), their derivatives with one factor
    replaced by ``0, cos u, sin u``, times ``coef`` (3^n, m). ``buf``: (n + 1, 3^n)."""
    n = q.shape[0]
    m = coef.shape[1]
    nf = coef.shape[0]
    s = np.empty(n)
    c = np.empty(n)
    for j in range(n):
        u = q[j] - centre[j]
        s[j] = math.sin(u)
        c[j] = math.cos(u)
    rows = n + 1 if jac else 1
    for r in range(rows):
        b = buf[r]
        b[0] = 1.0
        size = 1
        for j in range(n):
            if r == 1 + j:
                f0, f1, f2 = 0.0, c[j], s[j]
            else:
                f0, f1, f2 = 1.0, s[j], 1.0 - c[j]
            # in place, from the end: the new index of (k, a) is 3 k + a >= k
            for k in range(size - 1, -1, -1):
                v = b[k]
                b[3 * k] = v * f0
                b[3 * k + 1] = v * f1
                b[3 * k + 2] = v * f2
            size *= 3
        for i in range(m):
            out[r, i] = 0.0
        for k in range(nf):
            v = b[k]
            if v != 0.0:
                for i in range(m):
                    out[r, i] += v * coef[k, i]


@nb.njit(cache=True, nogil=True)
def trig_fk_jac(q, centre, coef, work, out):  # pragma: no cover - compiled
    """:func:`trig_rows`' output and derivatives without the features: the coefficient
    tensor ``(3,) * n + (m,)`` contracted one joint at a time from the last (the fastest
    index), carrying the derivatives of the joints contracted already (about a third of
    the arithmetic of forming the n + 1 feature rows: 7 joints, 2,187 terms).
    ``work``: (n + 1, 3^(n - 1), m); ``out``: (n + 1, m)."""
    n = q.shape[0]
    m = coef.shape[1]
    size = coef.shape[0] // 3
    j = n - 1
    u = q[j] - centre[j]
    s, c = math.sin(u), math.cos(u)
    omc = 1.0 - c
    for p in range(size):
        for i in range(m):
            a0 = coef[3 * p, i]
            a1 = coef[3 * p + 1, i]
            a2 = coef[3 * p + 2, i]
            work[0, p, i] = a0 + a1 * s + a2 * omc
            work[1 + j, p, i] = a1 * c + a2 * s
    for j in range(n - 2, -1, -1):
        size //= 3
        u = q[j] - centre[j]
        s, c = math.sin(u), math.cos(u)
        omc = 1.0 - c
        # in place, ascending: entry p is written after 3p .. 3p + 2 (>= p) are read
        if m <= 3:  # a position: the outputs inner-most
            for p in range(size):
                for i in range(m):
                    a0 = work[0, 3 * p, i]
                    a1 = work[0, 3 * p + 1, i]
                    a2 = work[0, 3 * p + 2, i]
                    work[0, p, i] = a0 + a1 * s + a2 * omc
                    work[1 + j, p, i] = a1 * c + a2 * s
                    for k in range(j + 1, n):
                        b0 = work[1 + k, 3 * p, i]
                        b1 = work[1 + k, 3 * p + 1, i]
                        b2 = work[1 + k, 3 * p + 2, i]
                        work[1 + k, p, i] = b0 + b1 * s + b2 * omc
            continue
        # more outputs (a pose's 12): each row's outputs in one contiguous loop, the same
        # numbers in another order of the loops (7 joints: 38 -> 26 us an evaluation)
        w0, wj = work[0], work[1 + j]
        for p in range(size):
            for i in range(m):
                a0 = w0[3 * p, i]
                a1 = w0[3 * p + 1, i]
                a2 = w0[3 * p + 2, i]
                w0[p, i] = a0 + a1 * s + a2 * omc
                wj[p, i] = a1 * c + a2 * s
            for k in range(j + 1, n):
                wk = work[1 + k]
                for i in range(m):
                    b0 = wk[3 * p, i]
                    b1 = wk[3 * p + 1, i]
                    b2 = wk[3 * p + 2, i]
                    wk[p, i] = b0 + b1 * s + b2 * omc
    for r in range(n + 1):
        for i in range(m):
            out[r, i] = work[r, 0, i]


@nb.njit(cache=True, nogil=True)
def _spd_solve(a, rhs, out):  # pragma: no cover - compiled
    """``a x = rhs`` for a symmetric positive definite ``a`` (Cholesky; ``a`` is
    overwritten); False when a pivot is not positive (a singular system)."""
    n = a.shape[0]
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, n):
            v = a[i, j]
            for k in range(j):
                v -= a[i, k] * a[j, k]
            a[i, j] = v / d
    for i in range(n):
        v = rhs[i]
        for k in range(i):
            v -= a[i, k] * out[k]
        out[i] = v / a[i, i]
    for i in range(n - 1, -1, -1):
        v = out[i]
        for k in range(i + 1, n):
            v -= a[k, i] * out[k]
        out[i] = v / a[i, i]
    return True


@nb.njit(cache=True, nogil=True)
def _sq(v):  # pragma: no cover - compiled
    t = 0.0
    for i in range(v.shape[0]):
        t += v[i] * v[i]
    return t


@nb.njit(cache=True, nogil=True)
def descend(
    q_lpa,
    y,
    w,
    corr,
    lo,
    hi,
    centre,
    coef,
    buf,
    a2,
    beta2,
    relaxes,
    refine_iter,
    evals_left,
    aim,
    max_step,
):  # pragma: no cover - compiled
    """``Retargeter._descend`` compiled: the LM iterations of the one-sample refinement
    ``|W (f(q) - y)|^2 + a2 |q - q_lpa|^2 + b2 |(q - q_lpa) - corr|^2`` from
    ``q_lpa + corr`` (``W = diag(w)``: the model's outputs weighted, 1 for a position),
    through the relaxation factors ``relaxes`` of ``beta2`` while the miss
    ``|W (f(q) - y)|`` stays above ``aim``. Returns the posture, its squared weighted
    miss and the evaluations left of ``evals_left``."""
    n = q_lpa.shape[0]
    m = y.shape[0]
    out = np.empty((n + 1, m))
    q = np.empty(n)
    for j in range(n):
        q[j] = min(max(q_lpa[j] + corr[j], lo[j]), hi[j])
    trig_fk_jac(q, centre, coef, buf, out)
    evals_left -= 1
    r = np.empty(m)
    jt = np.empty((n, m))  # the weighted Jacobian, transposed (a row per joint)
    for i in range(m):
        r[i] = (out[0, i] - y[i]) * w[i]
    for j in range(n):
        for i in range(m):
            jt[j, i] = out[1 + j, i] * w[i]
    dq = q - q_lpa
    dc = dq - corr
    rr, dqq, dcc = _sq(r), _sq(dq), _sq(dc)
    grad = np.empty(n)
    free = np.ones(n, dtype=np.bool_)
    jtj = np.empty((n, n))
    a = np.empty((n, n))
    rhs = np.empty(n)
    step = np.empty(n)
    q_t = np.empty(n)
    r_t = np.empty(m)
    dq_t = np.empty(n)
    dc_t = np.empty(n)
    for relax in relaxes:
        b2 = beta2 * relax
        cost = rr + a2 * dqq + b2 * dcc
        lam = 1e-4
        fresh = True
        bounded = False
        for _ in range(refine_iter):
            if fresh:
                bounded = False
                for j in range(n):
                    g = a2 * dq[j] + b2 * dc[j]
                    for i in range(m):
                        g += jt[j, i] * r[i]
                    grad[j] = g
                    if q[j] <= lo[j] or q[j] >= hi[j]:
                        bounded = True
                # joints at a range limit that the gradient pushes out are held
                for j in range(n):
                    free[j] = not (
                        bounded
                        and ((q[j] <= lo[j] and grad[j] > 0) or (q[j] >= hi[j] and grad[j] < 0))
                    )
                for j in range(n):
                    for k in range(j + 1):
                        v = 0.0
                        if free[j] and free[k]:
                            for i in range(m):
                                v += jt[j, i] * jt[k, i]
                        jtj[j, k] = v
                        jtj[k, j] = v
                    rhs[j] = -grad[j] if free[j] else 0.0
                fresh = False
            d = a2 + b2 + lam
            for j in range(n):
                for k in range(n):
                    a[j, k] = jtj[j, k]
                a[j, j] += d
            ok = _spd_solve(a, rhs, step)
            big = 0.0
            if ok:
                for j in range(n):
                    if not free[j]:
                        step[j] = 0.0
                    v = abs(step[j])
                    if not v <= big:  # NaN too
                        big = v
            if not ok or not math.isfinite(big):  # singular
                lam *= 10.0
                continue
            if big > max_step:
                f = max_step / big
                for j in range(n):
                    step[j] *= f
            for j in range(n):
                q_t[j] = min(max(q[j] + step[j], lo[j]), hi[j])
            if evals_left <= 0:
                break
            trig_fk_jac(q_t, centre, coef, buf, out)
            evals_left -= 1
            for i in range(m):
                r_t[i] = (out[0, i] - y[i]) * w[i]
            for j in range(n):
                dq_t[j] = q_t[j] - q_lpa[j]
                dc_t[j] = dq_t[j] - corr[j]
            rr_t, dqq_t, dcc_t = _sq(r_t), _sq(dq_t), _sq(dc_t)
            c_try = rr_t + a2 * dqq_t + b2 * dcc_t
            if c_try < cost:
                gain = (cost - c_try) / max(cost, 1e-300)
                q[:] = q_t
                r[:] = r_t
                dq[:] = dq_t
                dc[:] = dc_t
                for j in range(n):
                    for i in range(m):
                        jt[j, i] = out[1 + j, i] * w[i]
                cost = c_try
                rr, dqq, dcc = rr_t, dqq_t, dcc_t
                fresh = True
                lam = max(lam / 3.0, 1e-9)
                if gain < 1e-3 or math.sqrt(rr) < 1e-6:
                    break
            else:
                lam *= 5.0
                if lam > 1e4:
                    break
        if math.sqrt(rr) <= aim or beta2 == 0 or evals_left <= 0:
            break
    return q, rr, evals_left


@nb.njit(cache=True, nogil=True)
def chain_pose_jac(q, a0, a1, a2, t_o, z_o, t_tool, tip_rot, pos, rot, jac):  # pragma: no cover
    """The tool frame of a revolute chain at ``q`` (n,): its point ``pos`` (3,), its
    orientation ``rot`` (3, 3) and the geometric Jacobian ``jac`` (6, n) (linear rows,
    then angular), written into them. ``Arm._pose_chain``'s arithmetic with the joint
    rotation folded into its origin: joint i turns the frame by ``a0 + sin q a1 + cos q
    a2`` (``R_o (I + K^2)``, ``R_o K``, ``-R_o K^2`` of its axis ``K``), after moving it
    by ``t_o`` and with its world axis ``R z_o``."""
    n = q.shape[0]
    r = np.eye(3)
    p = np.zeros(3)
    org = np.empty((n, 3))
    axs = np.empty((n, 3))
    m = np.empty((3, 3))
    r2 = np.empty((3, 3))
    for i in range(n):
        for a in range(3):
            p[a] += r[a, 0] * t_o[i, 0] + r[a, 1] * t_o[i, 1] + r[a, 2] * t_o[i, 2]
        for a in range(3):
            org[i, a] = p[a]
            axs[i, a] = r[a, 0] * z_o[i, 0] + r[a, 1] * z_o[i, 1] + r[a, 2] * z_o[i, 2]
        s, c = math.sin(q[i]), math.cos(q[i])
        for a in range(3):
            for b in range(3):
                m[a, b] = a0[i, a, b] + s * a1[i, a, b] + c * a2[i, a, b]
        for a in range(3):
            for b in range(3):
                r2[a, b] = r[a, 0] * m[0, b] + r[a, 1] * m[1, b] + r[a, 2] * m[2, b]
        r[:, :] = r2
    for a in range(3):
        pos[a] = p[a] + r[a, 0] * t_tool[0] + r[a, 1] * t_tool[1] + r[a, 2] * t_tool[2]
        for b in range(3):
            rot[a, b] = r[a, 0] * tip_rot[0, b] + r[a, 1] * tip_rot[1, b] + r[a, 2] * tip_rot[2, b]
    for i in range(n):
        d0, d1, d2 = pos[0] - org[i, 0], pos[1] - org[i, 1], pos[2] - org[i, 2]
        z0, z1, z2 = axs[i, 0], axs[i, 1], axs[i, 2]
        jac[0, i] = z1 * d2 - z2 * d1
        jac[1, i] = z2 * d0 - z0 * d2
        jac[2, i] = z0 * d1 - z1 * d0
        jac[3, i], jac[4, i], jac[5, i] = z0, z1, z2


@nb.njit(cache=True, nogil=True)
def rotvec(m, out):  # pragma: no cover - compiled
    """The rotation vector (axis times angle, rad) of the rotation matrix ``m``, into
    ``out`` (3,): the angle from the trace and the skew part (atan2, accurate near 0),
    the axis from the symmetric part near pi (where the skew part vanishes)."""
    v0 = 0.5 * (m[2, 1] - m[1, 2])
    v1 = 0.5 * (m[0, 2] - m[2, 0])
    v2 = 0.5 * (m[1, 0] - m[0, 1])
    s = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    c = 0.5 * (m[0, 0] + m[1, 1] + m[2, 2] - 1.0)
    ang = math.atan2(s, c)
    if s > 1e-6 or c > 0:
        f = ang / s if s > 1e-300 else 1.0
        out[0], out[1], out[2] = v0 * f, v1 * f, v2 * f
        return
    # near pi: (m + I) / 2 = a a^T
    k = 0
    for i in range(1, 3):
        if m[i, i] > m[k, k]:
            k = i
    d = math.sqrt(max(0.5 * (m[k, k] + 1.0), 1e-300))
    for i in range(3):
        a = 0.5 * (m[i, k] + (1.0 if i == k else 0.0)) / d
        out[i] = a * ang
    if out[0] * v0 + out[1] * v1 + out[2] * v2 < 0:
        for i in range(3):
            out[i] = -out[i]


@nb.njit(cache=True, nogil=True)
def pose_ik(
    p_t,
    r_t,
    q0,
    lo,
    hi,
    a0,
    a1,
    a2,
    t_o,
    z_o,
    t_tool,
    tip_rot,
    weight,
    tol,
    max_iter,
    damping,
    max_step,
):  # pragma: no cover - compiled
    """The teacher's pose IK for one target, ``Arm.ik_pose``'s Levenberg-Marquardt
    (:func:`lpalfd.kinematics.solver.solve_pose_lm`) for a batch of one: the error
    ``[p_t - p, weight * log(r_t R^T)]``, the ``6 x 6`` damped system of the weighted
    geometric Jacobian, joints at a limit that the step pushes outward frozen and the
    step solved again, steps scaled to ``max_step``, accepted when the error norm drops
    (damping / 3, else x 5), until it is ``<= tol``, the damping passes 1e8 or
    ``max_iter`` steps (no nudges). Returns the posture, its weighted error norm (m),
    its tool point (3,) and orientation (3, 3)."""
    n = q0.shape[0]
    q = np.empty(n)
    for j in range(n):
        q[j] = min(max(q0[j], lo[j]), hi[j])
    pos = np.empty(3)
    rot = np.empty((3, 3))
    jac = np.empty((6, n))
    e = np.empty(6)
    rel = np.empty((3, 3))
    rv = np.empty(3)

    def _error(pos, rot, e):
        for a in range(3):
            for b in range(3):
                rel[a, b] = r_t[a, 0] * rot[b, 0] + r_t[a, 1] * rot[b, 1] + r_t[a, 2] * rot[b, 2]
        rotvec(rel, rv)
        t = 0.0
        for a in range(3):
            e[a] = p_t[a] - pos[a]
            e[3 + a] = weight * rv[a]
        for a in range(6):
            t += e[a] * e[a]
        return math.sqrt(t)

    chain_pose_jac(q, a0, a1, a2, t_o, z_o, t_tool, tip_rot, pos, rot, jac)
    r = _error(pos, rot, e)
    for a in range(3, 6):
        for j in range(n):
            jac[a, j] *= weight
    lam = damping
    free = np.ones(n, dtype=np.bool_)
    amat = np.empty((6, 6))
    y = np.empty(6)
    dq = np.empty(n)
    q_t = np.empty(n)
    pos_t = np.empty(3)
    rot_t = np.empty((3, 3))
    jac_t = np.empty((6, n))
    e_t = np.empty(6)
    for _ in range(max_iter):
        if r <= tol or lam > 1e8:
            break
        ok = True
        for attempt in range(2):  # the step; again without the joints it pushes out
            for a in range(6):
                for b in range(a + 1):
                    v = 0.0
                    for j in range(n):
                        if free[j]:
                            v += jac[a, j] * jac[b, j]
                    amat[a, b] = v
                    amat[b, a] = v
                amat[a, a] += lam
            ok = _spd_solve(amat, e, y)
            if not ok:
                break
            blocked = False
            for j in range(n):
                v = 0.0
                if free[j]:
                    for a in range(6):
                        v += jac[a, j] * y[a]
                dq[j] = v
                if attempt == 0 and ((q[j] <= lo[j] and v < 0) or (q[j] >= hi[j] and v > 0)):
                    free[j] = False
                    blocked = True
            if not blocked:
                break
        for j in range(n):
            free[j] = True
        if not ok:
            lam *= 10.0
            continue
        big = 0.0
        for j in range(n):
            big = max(big, abs(dq[j]))
        f = max_step / big if big > max_step else 1.0
        for j in range(n):
            q_t[j] = min(max(q[j] + f * dq[j], lo[j]), hi[j])
        chain_pose_jac(q_t, a0, a1, a2, t_o, z_o, t_tool, tip_rot, pos_t, rot_t, jac_t)
        r_t2 = _error(pos_t, rot_t, e_t)
        if r_t2 < r:
            q[:] = q_t
            pos[:] = pos_t
            rot[:, :] = rot_t
            e[:] = e_t
            for a in range(6):
                for j in range(n):
                    jac[a, j] = jac_t[a, j] * (weight if a >= 3 else 1.0)
            r = r_t2
            lam = max(lam / 3.0, 1e-12)
        else:
            lam *= 5.0
    return q, r, pos, rot
