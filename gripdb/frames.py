"""The grasp frame of DESIGN.md, vectorized over many grasps."""

from __future__ import annotations

import numpy as np

from .contours import Frame


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot products over the last axis of 3-vectors, ``a₀b₀ + a₁b₁ + a₂b₂`` term by term
    (not ``@``, whose summation order is the BLAS's): a query's quick path
    (:mod:`gripdb.quick`) lays out a few grasps with the same sums in plain Python, so its
    records are these, bit for bit."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def grasp_frames(
    frame_a: Frame,
    normal_b: np.ndarray,
    offset_b: float,
    placements: np.ndarray,
) -> dict[str, np.ndarray]:
    """Poses of grasps at ``placements`` ``(k, 3)`` (x, y, angle_rad in face A's frame).

    Returns ``x, y, z`` axes ``(k, 3)``, ``origin`` ``(k, 3)``, ``width`` ``(k,)`` and
    ``pose`` ``(k, 4, 4)``: y = -n_A (finger A's closing direction), x and z the jaw's u and
    v axes turned by the angle, x = y × z, origin midway between the planes.
    """
    p = np.asarray(placements, dtype=np.float64).reshape(-1, 3)
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    xax = c * frame_a.e1 + s * frame_a.e2
    zax = -s * frame_a.e1 + c * frame_a.e2
    yax = np.broadcast_to(-frame_a.normal, xax.shape)
    on_a = frame_a.to_3d(p[:, :2])
    width = (offset_b - dot3(on_a, normal_b)) / dot3(yax, normal_b)
    origin = on_a + 0.5 * width[:, None] * yax
    pose = np.zeros((len(p), 4, 4))
    pose[:, :3, 0], pose[:, :3, 1], pose[:, :3, 2], pose[:, :3, 3] = xax, yax, zax, origin
    pose[:, 3, 3] = 1.0
    return {"x": xax, "y": yax, "z": zax, "origin": origin, "width": width, "pose": pose, "on_a": on_a}


def contacts(
    frames: dict[str, np.ndarray], jaw: np.ndarray, normal: np.ndarray, offset: float
) -> np.ndarray:
    """Jaw polygon ``(m, 2)`` laid onto the plane ``normal · p = offset`` along each grasp's
    y axis: ``(k, m, 3)``.  For face A this is ``origin - (w/2)·y + u·x + v·z``; for face B
    ``origin + (w/2)·y + u·x + v·z`` (exactly on B's plane even when B is tilted)."""
    jaw = np.asarray(jaw, dtype=np.float64)
    q = (
        frames["on_a"][:, None, :]
        + jaw[None, :, :1] * frames["x"][:, None, :]
        + jaw[None, :, 1:2] * frames["z"][:, None, :]
    )
    y = frames["y"][:, None, :]
    t = (offset - dot3(q, normal)) / dot3(y, normal)
    return q + t[..., None] * y


def quaternions(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(k, 4)`` as ``(x, y, z, w)`` of rotation matrices ``(k, 3, 3)``,
    with ``w >= 0``.

    Hand-written (Markley's method, as scipy's ``Rotation.from_matrix`` computes it) because
    importing ``scipy.spatial`` (k-d trees, qhull, sparse matrices) costs a query more than
    laying out its answer; tests/test_answers.py checks it against scipy."""
    r = np.asarray(rot, dtype=np.float64).reshape(-1, 3, 3)
    if len(r) == 0:
        return np.zeros((0, 4))
    diag = np.einsum("kii->ki", r)
    decision = np.concatenate([diag, diag.sum(axis=1, keepdims=True)], axis=1)
    choice = decision.argmax(axis=1)
    q = np.empty((len(r), 4))
    rows = np.arange(len(r))
    # the largest of the trace and the diagonal picks the best-conditioned formula
    for i in range(3):
        sel = rows[choice == i]
        if not len(sel):
            continue
        j, k = (i + 1) % 3, (i + 2) % 3
        m = r[sel]
        q[sel, i] = 1 - decision[sel, 3] + 2 * m[:, i, i]
        q[sel, j] = m[:, j, i] + m[:, i, j]
        q[sel, k] = m[:, k, i] + m[:, i, k]
        q[sel, 3] = m[:, k, j] - m[:, j, k]
    sel = rows[choice == 3]
    m = r[sel]
    q[sel, 0] = m[:, 2, 1] - m[:, 1, 2]
    q[sel, 1] = m[:, 0, 2] - m[:, 2, 0]
    q[sel, 2] = m[:, 1, 0] - m[:, 0, 1]
    q[sel, 3] = 1 + decision[sel, 3]
    q /= np.linalg.norm(q, axis=1)[:, None]
    q[q[:, 3] < 0] *= -1
    return q
