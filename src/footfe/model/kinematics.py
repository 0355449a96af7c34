"""Rigid-body kinematics shared by the model spec and the FE items (mm, rad).

A rigid pose moves reference points ``X`` to ``x = c + R (X - c) + t``: a rotation ``R``
about a centre ``c`` (e.g. a joint centre), then a translation ``t``. Rotations are exact
(Rodrigues), never linearised in the angle.
"""

from __future__ import annotations

import numpy as np

__all__ = ["fit_rigid", "rigid_displacements", "rotation_matrix", "rotation_minus_identity", "skew"]


def skew(w: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``[w]x`` of a 3-vector (``skew(w) @ v == w x v``)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotation_minus_identity(axis: np.ndarray, angle: float) -> np.ndarray:
    """``R - I`` of a rotation by ``angle`` (rad) about the unit ``axis`` (Rodrigues),
    evaluated without cancellation for small angles."""
    S = skew(axis)
    return np.sin(angle) * S + 2.0 * np.sin(angle / 2.0) ** 2 * (S @ S)


def rotation_matrix(axis, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` (rad) about ``axis`` (any non-zero length).

    >>> import numpy as np
    >>> np.round(rotation_matrix([0, 0, 1], np.pi / 2) @ [1, 0, 0], 12).tolist()
    [0.0, 1.0, 0.0]
    """
    a = np.asarray(axis, dtype=float)
    n = np.linalg.norm(a)
    if a.shape != (3,) or not n > 0:
        raise ValueError(f"rotation axis must be a non-zero 3-vector, got {axis!r}")
    return np.eye(3) + rotation_minus_identity(a / n, float(angle))


def rigid_displacements(points, rotation=None, centre=(0.0, 0.0, 0.0), translation=(0.0, 0.0, 0.0)):
    """Displacements (mm) of ``points`` moved by the rigid pose ``x = c + R (X - c) + t``.

    Parameters
    ----------
    points : (n, 3) array, mm
        Reference coordinates.
    rotation : (3, 3) array or (3,) rotation vector (rad) or None
        The rotation about ``centre``; a 3-vector is an axis times angle (exponential map).
    centre : (3,) array, mm
        Centre of the rotation (e.g. a joint centre).
    translation : (3,) array, mm
        Translation applied after the rotation.

    >>> import numpy as np
    >>> u = rigid_displacements([[1.0, 0, 0]], rotation=[0, 0, np.pi / 2])
    >>> np.round(u, 12).tolist()
    [[-1.0, 1.0, 0.0]]
    """
    X = np.asarray(points, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {X.shape}")
    c = np.asarray(centre, dtype=float).reshape(3)
    t = np.asarray(translation, dtype=float).reshape(3)
    if rotation is None:
        A = np.zeros((3, 3))
    else:
        r = np.asarray(rotation, dtype=float)
        if r.shape == (3,):
            angle = float(np.linalg.norm(r))
            A = np.zeros((3, 3)) if angle == 0 else rotation_minus_identity(r / angle, angle)
        elif r.shape == (3, 3):
            if not np.allclose(r.T @ r, np.eye(3), atol=1e-10) or np.linalg.det(r) <= 0:
                raise ValueError("rotation matrix must be orthonormal with det = +1")
            A = r - np.eye(3)
        else:
            raise ValueError(f"rotation must be a (3, 3) matrix or a (3,) rotation vector, got shape {r.shape}")
    return (X - c) @ A.T + t


def fit_rigid(points, moved, centre=(0.0, 0.0, 0.0)):
    """The rigid pose that maps ``points`` (n >= 3, not collinear, mm) closest to ``moved``
    in the least-squares sense (Kabsch), as ``(rotation vector (rad), translation (mm))``
    about ``centre``: ``moved ~ c + R (points - c) + t``.

    >>> import numpy as np
    >>> X = np.array([[0.0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 3]])
    >>> x = X + rigid_displacements(X, [0, 0, 0.1], centre=(1, 1, 0), translation=(0.5, 0, 0))
    >>> r, t = fit_rigid(X, x, centre=(1, 1, 0))
    >>> (np.round(r, 12) + 0.0).tolist(), (np.round(t, 12) + 0.0).tolist()
    ([0.0, 0.0, 0.1], [0.5, 0.0, 0.0])
    """
    from scipy.spatial.transform import Rotation

    X = np.asarray(points, dtype=float)
    x = np.asarray(moved, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3 or X.shape != x.shape or len(X) < 3:
        raise ValueError(f"fit_rigid needs two (n >= 3, 3) point arrays of the same shape, got {X.shape}, {x.shape}")
    X0, x0 = X.mean(axis=0), x.mean(axis=0)
    U, _, Vt = np.linalg.svd((X - X0).T @ (x - x0))
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    c = np.asarray(centre, dtype=float).reshape(3)
    t = x0 + R @ (c - X0) - c  # the image of c, minus c
    return Rotation.from_matrix(R).as_rotvec(), t
