"""Moments of planar polygons: the contact patch of a jaw on a face, by closed forms.

A contact patch ``P = region ∩ placed jaw`` is described by seven integrals in the jaw's
own ``(u, v)`` frame, origin at the jaw's reference point (the closing axis)::

    ∫∫_P (1, u, v, u², v², u·v, sqrt(u² + v²)) dA          (MOMENT_FIELDS, in this order)

All seven are exact closed forms over the polygon's edges (no sampling, no quadrature):

* the polynomial ones by Green's theorem: for an edge ``p1 → p2`` with
  ``c = u1·v2 − u2·v1`` (twice the signed area of the triangle ``0, p1, p2``) the edge adds
  ``c/2``, ``c (u1 + u2)/6``, ``c (v1 + v2)/6``, ``c (u1² + u1 u2 + u2²)/12``,
  ``c (v1² + v1 v2 + v2²)/12`` and ``c (2 u1 v1 + u1 v2 + u2 v1 + 2 u2 v2)/24``;
* ``∫∫ r dA`` by the "fan" formula: with ``d`` the edge's unit direction,
  ``h = cross(p1, p2)/|p2 − p1|`` the origin's signed distance from its line and
  ``t_i = p_i · d``, the triangle ``0, p1, p2`` has
  ``∫∫ r dA = (h/6) [t ρ + h² asinh(t/|h|)]_{t1}^{t2}`` with ``ρ = sqrt(h² + t²)``
  (polar coordinates: ``∫ ρ(θ)³/3 dθ`` along the edge's line).

Summed over the edges of all rings, each edge's triangle counts with the sign of its
orientation, so the sums are the integrals over the rings read with the **non-zero** rule
(outer rings counter-clockwise, holes clockwise, winding number 0 or 1 everywhere; see
:mod:`gripdb.geometry`).  A ring run clockwise on its own gives the negated moments.

Hand-written (numpy) rather than taken from a library: shapely and manifold3d give areas
and centroids but not second moments, and no maintained package has the closed form of
``∫∫ r dA`` over a polygon.

The closed forms lose relative precision when the polygon is far from the origin compared
with its size (the edge terms grow like the distance, the sums do not); contact patches lie
under the jaw, whose reference point is near them, so that does not arise here.
"""

from __future__ import annotations

import numpy as np

#: the seven integrals, in the order of a moments vector (``(7,)`` or ``(k, 7)``)
MOMENT_FIELDS: tuple[str, ...] = ("area", "su", "sv", "suu", "svv", "suv", "sr")

#: the keys of :func:`patch_summary` / :func:`patch_summaries`
SUMMARY_FIELDS: tuple[str, ...] = (
    "area", "centroid_u", "centroid_v", "suu", "svv", "suv", "j", "mean_radius",
)

#: the summary fields that are ratios to the area (``None`` / NaN for an empty patch)
_RATIOS = ("centroid_u", "centroid_v", "mean_radius")

#: below this ``|h| / |p2 − p1|`` an edge's line passes through the origin as far as
#: ``∫∫ r dA`` can tell (its fan triangle has a relative size under 1e-150, far below any
#: rounding): it adds 0, and ``t/|h|`` cannot overflow
_FLAT_REL = 1e-150


def edge_moments(p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """Signed moments of the fan triangles ``(0, p1, p2)`` of many edges.

    Parameters
    ----------
    p1, p2 : (..., 2) float
        Edge start and end points, in the frame whose origin the moments are taken about.

    Returns
    -------
    moments : (..., 7) float64
        Per edge, the :data:`MOMENT_FIELDS` of its triangle with the origin, positive when
        ``0, p1, p2`` is counter-clockwise.  A polygon's moments are the sum over its edges.
    """
    p1 = np.asarray(p1, dtype=np.float64)
    p2 = np.asarray(p2, dtype=np.float64)
    x1, y1 = p1[..., 0], p1[..., 1]
    x2, y2 = p2[..., 0], p2[..., 1]
    c = x1 * y2 - x2 * y1
    out = np.empty(c.shape + (7,), dtype=np.float64)
    out[..., 0] = c / 2.0
    out[..., 1] = c * (x1 + x2) / 6.0
    out[..., 2] = c * (y1 + y2) / 6.0
    out[..., 3] = c * (x1 * x1 + x1 * x2 + x2 * x2) / 12.0
    out[..., 4] = c * (y1 * y1 + y1 * y2 + y2 * y2) / 12.0
    out[..., 5] = c * (2.0 * x1 * y1 + x1 * y2 + x2 * y1 + 2.0 * x2 * y2) / 24.0
    # ∫∫ r dA: the fan formula along each edge's line
    dx, dy = x2 - x1, y2 - y1
    length = np.hypot(dx, dy)
    ok = length > 0
    inv = np.where(ok, 1.0 / np.where(ok, length, 1.0), 0.0)
    h = c * inv
    ah = np.abs(h)
    live = ok & (ah > _FLAT_REL * length)
    safe_h = np.where(live, ah, 1.0)
    t1 = (x1 * dx + y1 * dy) * inv
    t2 = (x2 * dx + y2 * dy) * inv
    h2 = h * h
    rho1 = np.sqrt(h2 + t1 * t1)
    rho2 = np.sqrt(h2 + t2 * t2)
    bracket = (t2 * rho2 - t1 * rho1) + h2 * (np.arcsinh(t2 / safe_h) - np.arcsinh(t1 / safe_h))
    out[..., 6] = np.where(live, h / 6.0 * bracket, 0.0)
    return out


def polygon_moments(rings) -> np.ndarray:
    """The :data:`MOMENT_FIELDS` of a polygon about the origin, as one ``(7,)`` vector.

    Parameters
    ----------
    rings : list of (n, 2) float
        Rings under the non-zero rule (outer counter-clockwise, holes clockwise), each
        without a repeated closing vertex.  Rings of fewer than 3 vertices add nothing.

    Returns
    -------
    moments : (7,) float64
        ``∫∫ (1, u, v, u², v², u·v, sqrt(u² + v²)) dA``; all zero for no rings.
    """
    starts, ends = [], []
    for r in rings:
        r = np.asarray(r, dtype=np.float64).reshape(-1, 2)
        if len(r) < 3:
            continue
        starts.append(r)
        ends.append(np.roll(r, -1, axis=0))
    if not starts:
        return np.zeros(7)
    return edge_moments(np.concatenate(starts), np.concatenate(ends)).sum(axis=0)


def grouped_moments(vertices: np.ndarray, lengths, groups, n: int) -> np.ndarray:
    """The moments of many polygons at once, rings given back to back.

    Parameters
    ----------
    vertices : (N, 2) float
        The vertices of all rings, one ring after the other (no repeated closing vertex).
    lengths : (r,) int
        How many vertices each ring has (rings under 3 vertices add nothing).
    groups : (r,) int
        The polygon, ``0 <= groups[i] < n``, ring ``i`` belongs to.
    n : int
        How many polygons.

    Returns
    -------
    moments : (n, 7) float64
        Row ``g`` is :func:`polygon_moments` of the rings of group ``g`` (zeros for none).
    """
    lengths = np.asarray(lengths, dtype=np.int64).reshape(-1)
    out = np.zeros((n, 7))
    if len(lengths) == 0 or lengths.sum() == 0:
        return out
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 2)
    starts = np.cumsum(lengths) - lengths
    nxt = np.arange(len(vertices)) + 1
    nxt[starts + lengths - 1] = starts
    per_edge = edge_moments(vertices, vertices[nxt])
    owner = np.repeat(np.asarray(groups, dtype=np.int64).reshape(-1), lengths)
    keep = np.repeat(lengths >= 3, lengths)
    for j in range(7):
        out[:, j] = np.bincount(owner[keep], weights=per_edge[keep, j], minlength=n)
    return out


def padded_moments(polys: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """:func:`polygon_moments` of many single-ring polygons at once.

    Parameters
    ----------
    polys : (n, m, 2) float
        Vertices, padded; polygon ``i`` uses its first ``counts[i]``.
    counts : (n,) int

    Returns
    -------
    moments : (n, 7) float64
    """
    polys = np.asarray(polys, dtype=np.float64)
    counts = np.asarray(counts)
    n, m = polys.shape[:2]
    if n == 0 or m == 0:
        return np.zeros((n, 7))
    idx = np.arange(m)
    valid = (idx[None, :] < counts[:, None]) & (counts[:, None] >= 3)
    nxt = (idx[None, :] + 1) % np.maximum(counts[:, None], 1)
    p_next = np.take_along_axis(polys, nxt[..., None].repeat(2, axis=2), axis=1)
    per_edge = edge_moments(polys, p_next)
    return np.where(valid[..., None], per_edge, 0.0).sum(axis=1)


def translate_moments(moments: np.ndarray, offset) -> np.ndarray:
    """The moments of the same polygon translated by ``offset = (a, b)``: the area
    and the five polynomial fields (``sr`` has no such rule and is returned as NaN): first moments
    shift by area × offset, second moments by the parallel-axis terms.  Used by tests
    and by anyone who moves a patch's reference point."""
    m = np.asarray(moments, dtype=np.float64)
    a, b = float(offset[0]), float(offset[1])
    area, su, sv, suu, svv, suv = (m[..., i] for i in range(6))
    out = np.empty_like(m)
    out[..., 0] = area
    out[..., 1] = su + a * area
    out[..., 2] = sv + b * area
    out[..., 3] = suu + 2 * a * su + a * a * area
    out[..., 4] = svv + 2 * b * sv + b * b * area
    out[..., 5] = suv + a * sv + b * su + a * b * area
    out[..., 6] = np.nan
    return out


def patch_summaries(moments: np.ndarray, min_area: float = 0.0) -> dict[str, np.ndarray]:
    """:func:`patch_summary` of many patches: ``(k, 7)`` moments → a dict of ``(k,)`` arrays.

    Where ``area <= min_area`` (no contact, or a sliver the caller treats as none) the
    centroid and the mean radius are NaN; ``area``, the second moments and ``j`` are
    returned as they are (0 for an empty patch).
    """
    m = np.asarray(moments, dtype=np.float64).reshape(-1, 7)
    area = m[:, 0]
    some = area > min_area
    inv = np.where(some, 1.0 / np.where(some, area, 1.0), np.nan)
    return {
        "area": area.copy(),
        "centroid_u": m[:, 1] * inv,
        "centroid_v": m[:, 2] * inv,
        "suu": m[:, 3].copy(),
        "svv": m[:, 4].copy(),
        "suv": m[:, 5].copy(),
        "j": m[:, 3] + m[:, 4],
        "mean_radius": m[:, 6] * inv,
    }


def patch_summary(moments, min_area: float = 0.0) -> dict[str, float | None]:
    """What the security model reads from one patch's moments ``(7,)``.

    Returns
    -------
    dict with the keys of :data:`SUMMARY_FIELDS`:
        ``area`` (∫ dA); ``centroid_u``, ``centroid_v`` (``su/area``, ``sv/area``);
        ``suu = ∫u²``, ``svv = ∫v²``, ``suv = ∫uv`` about the jaw's origin; ``j = suu + svv``
        the polar second moment about the origin; ``mean_radius = sr/area`` the mean
        distance of the patch from the origin.  When ``area <= min_area`` (no contact)
        ``centroid_u``, ``centroid_v`` and ``mean_radius`` are ``None``; the others are
        returned as they are (0 for an empty patch).
    """
    m = np.asarray(moments, dtype=np.float64).reshape(7)
    s = patch_summaries(m[None, :], min_area)
    empty = not float(m[0]) > min_area
    return {k: None if empty and k in _RATIOS else float(s[k][0]) for k in SUMMARY_FIELDS}
