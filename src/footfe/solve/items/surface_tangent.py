"""Exact tangent of the node-to-surface contact (:class:`~footfe.solve.items.NodeToSurfaceContact`,
units mm, N): per active slave the derivative of its residual over the 7 nodes it
couples (the slave, its projection triangle, its friction anchor's triangle), checked
against finite differences of the residual in tests/solve_items.
"""

from __future__ import annotations

import numpy as np

__all__ = ["local_tangents", "skew"]


def skew(v):
    """``(m, 3, 3)`` cross-product matrices: ``skew(v) @ w = v x w``.

    >>> import numpy as np
    >>> float(skew(np.array([[1.0, 2.0, 3.0]]))[0] @ np.array([4.0, 5.0, 6.0]) @ np.array([1.0, 0.0, 0.0]))
    -3.0
    """
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return S


def local_tangents(x, triangles, tr, on, friction, elastic_slip, kt):
    """Exact derivative of the residual of the active slaves ``on``, ``(m, 21, 21)``
    over the 7 nodes (slave, the 3 nodes of its projection triangle, the 3 of its
    friction anchor's triangle; x, y, z each).

    With ``m~ = (x_2 - x_1) x (x_3 - x_1)``, ``n = m~ / |m~|`` and the projection weights
    written without the projection, ``N_a = ((x_b - x_s) x (x_c - x_s)) . m~ / |m~|^2``
    (a, b, c cyclic), every term is differentiated: the penalty (``dg = n . (dx_s -
    N_a dx_a)``), the rotation of the normal (``dn = (I - n n) / |m~| (x_k+2 - x_k+1)
    x dx_k``), the moving projection weights that share the force among the master
    nodes, and for friction the slip measured in the rotating tangent plane.

    ``x``: current nodal coordinates (mm); ``triangles``: the master triangles; ``tr``: the
    contact's evaluation at ``x`` (the dict of its per-slave arrays); ``on``:
    the active slaves; ``friction``: Coulomb coefficient; ``elastic_slip``: mm or None;
    ``kt``: tangential penalty (N/mm) of each slave in ``on``."""
    m = len(on)
    eye = np.eye(3)
    xt = x[triangles[tr["tri"][on]]]  # (m, 3 nodes, 3)
    xs = tr["xs"][on]
    n = tr["nrm"][on]
    N = tr["w"][on]
    mt = np.cross(xt[:, 1] - xt[:, 0], xt[:, 2] - xt[:, 0])
    mm = np.einsum("ai,ai->a", mt, mt)
    lm = np.sqrt(mm)
    P = eye - np.einsum("ai,aj->aij", n, n)
    # columns: 0:3 slave, 3+3k: projection triangle node k, 12+3k: anchor node k
    dn = np.zeros((m, 3, 21))
    for k in range(3):
        dk = xt[:, (k + 2) % 3] - xt[:, (k + 1) % 3]
        dn[:, :, 3 + 3 * k: 6 + 3 * k] = np.einsum("aij,ajk->aik", P, skew(dk)) / lm[:, None, None]
    dg = np.zeros((m, 21))
    dg[:, 0:3] = n
    for k in range(3):
        dg[:, 3 + 3 * k: 6 + 3 * k] = -N[:, k, None] * n
    dfn = -tr["dfn"][on][:, None] * dg  # d fn / dx (penetration s = -g)
    fn = tr["fn"][on]
    dF = np.einsum("ai,aj->aij", n, dfn) + fn[:, None, None] * dn
    if friction > 0:
        mu = friction
        xa = np.einsum("ai,aij->aj", tr["a_w"][on], x[triangles[tr["a_tri"][on]]])
        dvec = xs - xa
        Bt = np.zeros((m, 3, 21))
        Bt[:, :, 0:3] = eye
        for k in range(3):
            Bt[:, :, 12 + 3 * k: 15 + 3 * k] = -tr["a_w"][on][:, k, None, None] * eye
        dn_d = np.einsum("ai,aij->aj", dvec, dn)  # d(n . d) from the rotation
        de = (np.einsum("aij,ajk->aik", P, Bt) - np.einsum("a,aij->aij", np.einsum("ai,ai->a", dvec, n), dn)
              - np.einsum("ai,aj->aij", n, dn_d))  # e = (I - n n) d
        stick = tr["stick"][on] & tr["old"][on]
        slide = tr["slip"][on]
        dFt = np.zeros((m, 3, 21))
        dFt[stick] = -kt[stick, None, None] * de[stick]
        if elastic_slip is not None:  # kt = mu fn / slip follows the normal force
            e = dvec - np.einsum("ai,ai->a", dvec, n)[:, None] * n
            dFt[stick] -= (mu / elastic_slip) * np.einsum("ai,aj->aij", e[stick], dfn[stick])
        if np.any(slide):
            # ft = mu fn phi(z) t: z = kt |e| / (mu fn), t = -e / |e|
            th = tr["t_hat"][on][slide]
            en = np.maximum(tr["e_norm"][on][slide], 1e-300)
            phi, dphi = tr["phi"][on][slide], tr["dphi"][on][slide]
            # d(z)/d(fn) = -z / fn with a constant kt; 0 with kt proportional to fn
            cz = 0.0 if elastic_slip is not None else tr["phi_z"][on][slide]
            tt = np.einsum("ai,aj->aij", th, th)
            proj = (eye - tt) * (fn[slide] * phi / en)[:, None, None]
            dFt[slide] = (mu * np.einsum("ai,aj->aij", th, dfn[slide]) * (phi - cz)[:, None, None]
                          - mu * np.einsum("aij,ajk->aik", proj, de[slide])
                          - (kt[slide] * dphi)[:, None, None] * np.einsum("aij,ajk->aik", tt, de[slide]))
        dF = dF + dFt
    # derivatives of the weights N_a
    dN = np.zeros((m, 3, 21))
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        Ta = np.cross(xt[:, b] - xs, xt[:, c] - xs)
        dN[:, a, 0:3] = np.cross(mt, xt[:, c] - xt[:, b])
        dN[:, a, 3 + 3 * b: 6 + 3 * b] += np.cross(xt[:, c] - xs, mt)
        dN[:, a, 3 + 3 * c: 6 + 3 * c] += np.cross(mt, xt[:, b] - xs)
        for k in range(3):
            dk = xt[:, (k + 2) % 3] - xt[:, (k + 1) % 3]
            dN[:, a, 3 + 3 * k: 6 + 3 * k] += np.cross(Ta, dk) - 2 * N[:, a, None] * np.cross(mt, dk)
    dN /= mm[:, None, None]
    F = tr["force"][on]
    # residual: -F on the slave, N_a F on the master nodes of the projection
    K = np.zeros((m, 21, 21))
    K[:, 0:3] = -dF
    for a in range(3):
        K[:, 3 + 3 * a: 6 + 3 * a] = N[:, a, None, None] * dF + np.einsum("ai,aj->aij", F, dN[:, a])
    return K
