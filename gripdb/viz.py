"""Pictures of stored grasps, read from the database only.

* :func:`plot_grasps` draws, like the paper's Fig. 6, one face pair per panel in face A's
  2-D frame: face A (filled, holes left open), face B projected into A's frame (dashed), the
  grasp centres at the threshold (small circles), a spread-out selection of jaw footprints
  and each drawn footprint's intersection with face A (filled red) and with face B (red
  hatching), computed with pyclipper.
  For a gripper with a body, each centre says whether its grasps' bodies meet the part:
  a green dot where every angle is collision-free (*reachable*), a green ring where some
  are, a grey cross where none is; footprints are drawn for reachable grasps only, and the
  titles count "N reachable of M".
* :func:`export_scene` writes the part's mesh with the best grasps' contact polygons as thin
  coloured plates on both faces, as ``.glb`` or a self-contained ``.html`` viewer; with
  ``body``, also each grasp's gripper body (the volumes the collision check sees: each
  finger's sweep from pre-grasp to contact, and the palm) as one semi-transparent mesh.

matplotlib is imported inside the functions (Agg backend), so ``import gripdb`` stays light.
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import dataclass, field

import numpy as np

from .errors import GripdbError, NotFoundError, SettingsError
from .files import write_atomic
from .geometry import Region, place, signed_area
from .placement import project_region
from .security import DEFAULT_ACCEL, MAX_ACCEL, check_positive, run_basis, worst_case
from .store import reads, repo

#: colours (RGB 0..1); the tests look for INTERSECTION_RGB in the pictures
INTERSECTION_RGB = (0.86, 0.08, 0.08)
INTERSECTION_ALPHA = 0.55
FACE_A_FILL = (0.80, 0.87, 0.95)
FACE_A_EDGE = (0.12, 0.30, 0.62)
FACE_B_EDGE = (0.95, 0.55, 0.05)
FOOTPRINT_EDGE = (0.10, 0.10, 0.10)
CENTRE_COLOUR = (0.25, 0.25, 0.25)
#: grippers with a body: centres with collision-free grasps (dots, rings), centres where all collide (crosses)
REACHABLE_RGB = (0.05, 0.62, 0.30)
COLLIDING_RGB = (0.52, 0.52, 0.52)
#: grippers with a body, in the scene: the body's opacity (0..255)
BODY_ALPHA = 80

#: how far contact plates stand off the face, and how thick they are (mm)
PLATE_GAP = 0.05
PLATE_THICKNESS = 0.3


@dataclass
class Panel:
    """One face pair (one way round) of a stored run, in face A's 2-D frame."""

    pair: int
    reversed: bool
    surface_a: int
    surface_b: int
    separation: float
    region_a: Region
    region_b: Region  # face B projected into A's frame
    jaw_a: np.ndarray
    jaw_b: np.ndarray
    placements: np.ndarray  # (k, 3): x, y, angle in radians
    overlap_a: np.ndarray
    overlap_b: np.ndarray
    #: per placement: 0 the body meets nothing, else its collision bits; -1 without a body
    collision: np.ndarray | None = None
    drawn: list[int] = field(default_factory=list)  # indices into placements
    #: per placement: the grasp's security (worst case; NaN unknown); None: not asked for
    security: np.ndarray | None = None
    #: the part's centre of mass in face A's frame (x, y), when security is drawn
    com: np.ndarray | None = None

    def centre_security(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres ``(n, 2)`` with a collision-free grasp of known security, and the best
        security among those grasps at each."""
        centres, inverse = np.unique(np.round(self.placements[:, :2], 9), axis=0, return_inverse=True)
        inverse = inverse.ravel()
        sec = np.where(self.free & np.isfinite(self.security), self.security, -np.inf)
        best = np.full(len(centres), -np.inf)
        np.maximum.at(best, inverse, sec)
        known = np.isfinite(best)
        return centres[known], best[known]

    @property
    def count(self) -> int:
        return len(self.placements)

    @property
    def centres(self) -> np.ndarray:
        return np.unique(np.round(self.placements[:, :2], 9), axis=0)

    @property
    def bodied(self) -> bool:
        """Whether the grasps were checked against a gripper body."""
        return self.collision is not None and bool(len(self.collision)) and bool((self.collision >= 0).all())

    @property
    def free(self) -> np.ndarray:
        """Per placement: collision-free (every one for a gripper without a body)."""
        if self.collision is None:
            return np.ones(self.count, dtype=bool)
        return self.collision <= 0

    @property
    def reachable(self) -> int:
        """Collision-free grasps (all of them for a gripper without a body)."""
        return int(self.free.sum())

    def centre_split(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centres ``(n, 2)`` where every grasp is collision-free, where some are, and where
        every grasp's body meets the part."""
        centres, inverse = np.unique(np.round(self.placements[:, :2], 9), axis=0, return_inverse=True)
        inverse = inverse.ravel()
        free = np.bincount(inverse, weights=self.free, minlength=len(centres))
        total = np.bincount(inverse, minlength=len(centres))
        return centres[free == total], centres[(free > 0) & (free < total)], centres[free == 0]


@dataclass
class PlotData:
    part: str
    gripper: str
    min_overlap: float
    panels: list[Panel]
    total: int
    #: collision-free grasps of all panels at the threshold (None: the gripper has no body)
    reachable: int | None = None
    #: the run that answered and its part version
    run_id: int | None = None
    part_hash: str = ""
    #: what the security drawn rests on (gripdb.security.run_basis), None: not drawn
    security: dict | None = None

    @property
    def bodied(self) -> bool:
        return self.reachable is not None


def load_plot_data(store, part: str, gripper: str, min_overlap: float = 100.0,
                   select: dict | None = None, security: bool = False,
                   accel: float = DEFAULT_ACCEL) -> PlotData:
    """Every (pair, way round) of the run that answers for ``part`` × ``gripper``
    (:func:`gripdb.store.reads.answering_runs`) that has grasps at ``min_overlap``, most
    grasps first (for a gripper with a body: most collision-free grasps first, colliding
    ones kept, with their ``collision`` bits); from the database only.  ``select`` (``run``,
    ``distance``, ``rotations``) chooses another run, as for a query.  ``security``: each
    grasp's worst-case security for the part's weight times ``accel`` (g) too."""
    if security:
        accel = check_positive(accel, "the acceleration factor", MAX_ACCEL, " g", "accel")
    with store.read() as s:
        answering = reads.answering_runs(s, part, gripper, **(select or {}))
        reads.check_threshold(answering, min_overlap)
        a = answering[-1]
        bare = security and a.run.id in reads.runs_without_patches(s, [a.run.id])
        geo = reads.run_geometry(s, a)
        cols = reads.grasp_columns(s, [a.run.id], [reads.min_overlap_clause([a], min_overlap)])
    groups: dict[tuple[int, bool], np.ndarray] = {}
    keys = list(zip(cols["pair"].tolist(), cols["reversed"].tolist(), strict=True))
    for k, key in enumerate(keys):
        groups.setdefault((int(key[0]), bool(key[1])), []).append(k)
    basis = None
    if security:
        basis = run_basis(a.part, a.gripper, accel, no_patches=bare)
    if basis is not None and "k" not in basis:
        raise NotFoundError(f"no grasp security for part {a.name!r}: {basis['reason']}")
    panels = []
    for (pidx, rev), rows in groups.items():
        ia, ib = geo.faces(pidx, rev)
        fa, fb = geo.frame(ia), geo.frame(ib)
        reg_a = Region(rings=[np.asarray(x, dtype=np.float64) for x in geo.surfaces[ia].rings])
        reg_b = project_region(Region(rings=[np.asarray(x, dtype=np.float64)
                                             for x in geo.surfaces[ib].rings]), fb, fa)
        rows = np.asarray(rows)
        placements = np.column_stack([cols["x"][rows], cols["y"][rows],
                                      np.radians(cols["angle_deg"][rows])])
        panels.append(Panel(pidx, rev, ia, ib, float(geo.pairs[pidx].separation), reg_a, reg_b,
                            geo.jaw_a, geo.jaw_b, placements, cols["overlap_a"][rows],
                            cols["overlap_b"][rows], np.asarray(cols["collision"][rows], dtype=np.int64)))
        if basis is not None:
            panels[-1].security = worst_case(basis["k"], cols["twist_lever"][rows])["security"]
            panels[-1].com = fa.to_2d(np.asarray(basis["center_mass"])[None, :])[0]
    panels.sort(key=lambda x: (-x.reachable, -x.count, x.pair, x.reversed))
    bodied = a.gripper.body is not None
    reachable = int((np.asarray(cols["collision"]) == 0).sum()) if bodied else None
    return PlotData(a.name, a.gripper.name, float(min_overlap), panels, len(keys), reachable,
                    a.run.id, a.part.content_hash, basis)


def spread_out(points: np.ndarray, k: int, min_distance: float = 0.0) -> list[int]:
    """Indices of up to ``k`` of ``points`` (n, d) far from each other: farthest-point
    sampling from the first point, stopping when the farthest point left is nearer than
    ``min_distance`` to a chosen one."""
    n = len(points)
    if n == 0 or k <= 0:
        return []
    chosen = [0]
    d = np.linalg.norm(points - points[0], axis=1)
    d[0] = -1.0
    while len(chosen) < min(k, n):
        i = int(np.argmax(d))
        if d[i] < max(min_distance, 1e-12):
            break
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(points - points[i], axis=1))
        d[chosen] = -1.0
    return chosen


def pick_footprints(placements: np.ndarray, k: int, min_distance: float = 0.0) -> list[int]:
    """Up to ``k`` grasps to draw: spread-out centres (:func:`spread_out`) at least
    ``min_distance`` apart (so that footprints stay readable), each with the angle drawn
    least so far (angles a half turn apart count as one), the best grasp on ties."""
    centres, inverse = np.unique(np.round(placements[:, :2], 9), axis=0, return_inverse=True)
    inverse = inverse.ravel()
    # start from the best grasp's centre (placements come best first)
    order = np.r_[inverse[0], np.setdiff1d(np.arange(len(centres)), [inverse[0]])]
    chosen_c = order[spread_out(centres[order], k, min_distance)]
    turn = np.round(np.degrees(placements[:, 2]) % 180.0, 6)
    used: dict[float, int] = {}
    out: list[int] = []
    for c in chosen_c:
        cand = np.flatnonzero(inverse == c)
        i = int(min(cand, key=lambda j: (used.get(turn[j], 0), j)))
        used[turn[i]] = used.get(turn[i], 0) + 1
        out.append(i)
    return out


def intersection(region: Region, polygons: list[np.ndarray]) -> list[np.ndarray]:
    """``region ∩ (union of polygons)`` as rings (outer counter-clockwise, holes clockwise),
    with pyclipper."""
    import pyclipper

    from .clipping.clipper import clipper_scale, to_int_paths

    if not region.rings or not len(polygons):
        return []
    polys = [np.asarray(q, dtype=np.float64) for q in polygons]
    scale = clipper_scale(region, np.concatenate(polys))
    pc = pyclipper.Pyclipper()
    pc.AddPaths(to_int_paths(region.rings, scale), pyclipper.PT_SUBJECT, True)
    # each jaw polygon oriented counter-clockwise, so the non-zero rule takes their union
    pc.AddPaths(to_int_paths([q if signed_area(q) > 0 else q[::-1] for q in polys], scale),
                pyclipper.PT_CLIP, True)
    sol = pc.Execute(pyclipper.CT_INTERSECTION, pyclipper.PFT_NONZERO, pyclipper.PFT_NONZERO)
    return [np.asarray(p, dtype=np.float64) / scale for p in sol if len(p) >= 3]


def _path(rings):
    """A matplotlib compound path of closed rings (non-zero rule: holes run the other way)."""
    from matplotlib.path import Path

    verts, codes = [], []
    for r in rings:
        r = np.asarray(r, dtype=np.float64)
        verts.extend(r.tolist() + [r[0].tolist()])
        codes.extend([Path.MOVETO] + [Path.LINETO] * (len(r) - 1) + [Path.CLOSEPOLY])
    return Path(np.asarray(verts), codes)


def _panel_title(p: Panel, n_drawn: int) -> str:
    way = ", finger A on b" if p.reversed else ""
    head = f"pair {p.pair} (surfaces {p.surface_a}/{p.surface_b}{way}, width {p.separation:.4g} mm)\n"
    if p.bodied:
        return head + (f"{p.reachable} reachable of {p.count} grasps at {len(p.centres)} centres, "
                       f"{n_drawn} footprints drawn\n{_colliding_note(p)}")
    return head + f"{p.count} grasps at {len(p.centres)} centres, {n_drawn} footprints drawn"


def _colliding_note(p: Panel) -> str:
    """How many grasps collide, and which volumes their bodies hit
    (``"2598 collide: palm 2598, finger A 3"``; a grasp may hit several)."""
    from .body import FINGER_A, FINGER_B, PALM

    hit = p.collision[p.collision > 0]
    if not len(hit):
        return "no grasp's body meets the part"
    parts = [(name, int(((hit & bit) != 0).sum())) for name, bit in
             (("palm", PALM), ("finger A", FINGER_A), ("finger B", FINGER_B))]
    return f"{len(hit)} collide: " + ", ".join(f"{name} {n}" for name, n in parts if n)


def draw_panel(ax, p: Panel, max_footprints: int) -> None:
    from matplotlib.patches import PathPatch

    ax.add_patch(PathPatch(_path(p.region_a.rings), facecolor=FACE_A_FILL, edgecolor=FACE_A_EDGE,
                           lw=1.2, zorder=1, label="face A"))
    ax.add_patch(PathPatch(_path(p.region_b.rings), facecolor="none", edgecolor=FACE_B_EDGE,
                           lw=1.2, ls=(0, (5, 3)), zorder=2, label="face B (projected)"))
    jaw_size = float(min(np.ptp(p.jaw_a, axis=0)))
    if p.security is not None:
        _draw_security(ax, p)
        free = np.flatnonzero(p.free)
        p.drawn = ([int(free[i]) for i in pick_footprints(p.placements[free], max_footprints,
                                                          min_distance=jaw_size)]
                   if len(free) else [])
    elif p.bodied:
        every, some, none = p.centre_split()
        if len(every):
            ax.plot(*every.T, "o", ms=2.6, mfc=REACHABLE_RGB, mec=REACHABLE_RGB, mew=0.5,
                    zorder=5.5, label="reachable at every angle")
        if len(some):
            ax.plot(*some.T, "o", ms=2.6, mfc="none", mec=REACHABLE_RGB, mew=0.7,
                    zorder=5.5, label="reachable at some angles")
        if len(none):
            ax.plot(*none.T, "x", ms=2.8, color=COLLIDING_RGB, mew=0.7, zorder=5.4,
                    label="colliding at every angle")
        # footprints of reachable grasps only
        free = np.flatnonzero(p.free)
        p.drawn = ([int(free[i]) for i in pick_footprints(p.placements[free], max_footprints,
                                                          min_distance=jaw_size)]
                   if len(free) else [])
    else:
        cx, cy = p.centres.T
        ax.plot(cx, cy, "o", ms=2.2, mfc="none", mec=CENTRE_COLOUR, mew=0.6, zorder=5.5,
                label="grasp centres")
        p.drawn = pick_footprints(p.placements, max_footprints, min_distance=jaw_size)
    feet_a = [place(p.jaw_a, p.placements[i]) for i in p.drawn]
    feet_b = [place(p.jaw_b, p.placements[i]) for i in p.drawn]
    # one patch per face for the union of the drawn jaws' intersections: overlapping
    # footprints do not stack up darker
    inter_a = intersection(p.region_a, feet_a)
    if inter_a:
        ax.add_patch(PathPatch(_path(inter_a), facecolor=INTERSECTION_RGB, edgecolor="none",
                               alpha=INTERSECTION_ALPHA, zorder=4, label="jaw ∩ face A"))
    inter_b = intersection(p.region_b, feet_b)
    if inter_b:
        ax.add_patch(PathPatch(_path(inter_b), facecolor="none", edgecolor=INTERSECTION_RGB,
                               hatch="////", lw=0, zorder=5, label="jaw ∩ face B"))
    differ = p.jaw_a.shape != p.jaw_b.shape or not np.allclose(p.jaw_a, p.jaw_b)
    r = 0.25 * float(np.ptp(p.jaw_a[:, 1]))
    for n, i in enumerate(p.drawn):
        ax.add_patch(PathPatch(_path([feet_a[n]]), facecolor="none", edgecolor=FOOTPRINT_EDGE, lw=0.9,
                               zorder=6, label="jaw footprint (tick: approach)" if n == 0 else None))
        if differ:
            ax.add_patch(PathPatch(_path([feet_b[n]]), facecolor="none", edgecolor=FOOTPRINT_EDGE,
                                   lw=0.7, ls=":", zorder=6))
        x, y, a = p.placements[i]
        # a tick from the centre along the jaw's v axis (the approach direction)
        ax.plot([x, x - r * math.sin(a)], [y, y + r * math.cos(a)], "-", color=FOOTPRINT_EDGE,
                lw=0.9, zorder=7)
        ax.plot([x], [y], "o", ms=3, color=FOOTPRINT_EDGE, zorder=7)
    pts = np.concatenate(p.region_a.rings + p.region_b.rings)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.05 * float(max(hi - lo)) + 1.0
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x in face A's frame (mm)")
    ax.set_ylabel("y (mm)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title(_panel_title(p, len(p.drawn)), fontsize=9)


#: security drawn on a log scale from this to its inverse, 1 (holds, no margin) in the middle
SECURITY_SPAN = 10.0


def _draw_security(ax, p: Panel) -> None:
    """Grasp centres coloured by the best security of their collision-free grasps (red
    below 1: slips or twists out; green above), grey crosses where none is collision-free,
    a star at the centre of mass seen in face A, and a colour bar."""
    from matplotlib.colors import LogNorm

    centres, best = p.centre_security()
    if p.bodied:
        _, _, none = p.centre_split()
        if len(none):
            ax.plot(*none.T, "x", ms=2.8, color=COLLIDING_RGB, mew=0.7, zorder=5.4,
                    label="colliding at every angle")
    if len(centres):
        norm = LogNorm(vmin=1 / SECURITY_SPAN, vmax=SECURITY_SPAN, clip=True)
        sc = ax.scatter(centres[:, 0], centres[:, 1], c=best, cmap="RdYlGn", norm=norm, s=9,
                        edgecolors="none", zorder=5.5, label="grasp centres (colour: security)")
        cax = ax.inset_axes([1.02, 0.05, 0.03, 0.9])
        bar = ax.figure.colorbar(sc, cax=cax)
        # plain labels (0.1, 1, 10): the log scale's default 10^k labels go through mathtext
        from matplotlib.ticker import FuncFormatter

        bar.ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        bar.ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))
        bar.set_label("security (best at the centre; ≥ 1 holds)", fontsize=7)
        bar.ax.tick_params(labelsize=7)
    if p.com is not None:
        ax.plot([p.com[0]], [p.com[1]], "*", ms=9, mfc="white", mec="black", mew=0.8, zorder=8,
                label="centre of mass (seen in face A)")


def plot_grasps(
    store, part: str, gripper: str, out: str, pair: int | None = None, all_pairs: bool = False,
    min_overlap: float = 100.0, max_footprints: int = 12, dpi: int = 130, select: dict | None = None,
    security: bool = False, accel: float = DEFAULT_ACCEL,
) -> PlotData:
    """Draw a part's stored grasps for one gripper to ``out`` (.png, .svg, .pdf, …).

    One face pair (``pair``; by default the one with the most grasps at ``min_overlap``) or,
    with ``all_pairs``, one panel per pair that has grasps at the threshold.  ``security``
    colours the grasp centres by security (for the part's weight times ``accel``).
    """
    if max_footprints < 0:
        raise SettingsError(f"the footprints to draw must be >= 0, got {max_footprints}",
                            field="max_footprints")
    data = load_plot_data(store, part, gripper, min_overlap, select, security, accel)
    if not data.panels:
        raise NotFoundError(f"no grasps of part {part!r} with gripper {gripper!r} at "
                            f"{min_overlap:g} % overlap", hint="try a lower overlap threshold")
    if all_pairs:
        panels = data.panels
    elif pair is not None:
        panels = [p for p in data.panels if p.pair == pair]
        if not panels:
            have = ", ".join(str(i) for i in sorted({p.pair for p in data.panels}))
            raise NotFoundError(f"pair {pair} of part {part!r} has no grasps at {min_overlap:g} %",
                                hint=f"pairs with grasps: {have}")
    else:
        panels = data.panels[:1]

    try:
        import matplotlib
    except ImportError as exc:
        raise GripdbError("'gripdb plot' needs matplotlib, which is not installed",
                          hint="pip install matplotlib") from exc

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(panels)
    ncols = min(n, max(1, math.ceil(math.sqrt(n))))
    nrows = math.ceil(n / ncols)
    spans = [np.ptp(np.concatenate(p.region_a.rings + p.region_b.rings), axis=0) for p in panels]
    ratio = float(np.clip(np.mean([sy / max(sx, 1e-9) for sx, sy in spans]), 0.35, 1.6))
    w = 7.0 if n == 1 else 4.8
    h = (w - 0.9) * ratio + 0.8  # the panel's title and axis labels
    legend_in, title_in = 0.8, 0.6  # inches kept for the legend and the title
    if data.bodied:  # a third line in each panel's title, a third row of legend entries
        h, legend_in = h + 0.15, 1.0
    if security:  # a colour bar beside each panel, a third line in the title
        w, title_in = w + 0.8, title_in + 0.2
    fig, axes = plt.subplots(nrows, ncols, figsize=(max(w * ncols, 7.0), h * nrows + legend_in + title_in),
                             squeeze=False)
    try:
        for ax, p in zip(axes.ravel(), panels, strict=False):
            draw_panel(ax, p, max_footprints)
        for ax in axes.ravel()[n:]:
            ax.set_visible(False)
        shown = sum(p.count for p in panels)
        what = f"{n} pairs" if n > 1 else f"pair {panels[0].pair}"
        if data.bodied:
            reach = sum(p.reachable for p in panels)
            line = f"{what}: {reach} reachable (collision-free) of {shown} grasps"
            if shown < data.total:
                line += f" · the part: {data.reachable} of {data.total}"
        else:
            line = f"{what}: {shown} of the part's {data.total} grasps at this threshold"
        if security:
            sec = np.concatenate([p.security[p.free] for p in panels])
            sec = sec[np.isfinite(sec)]
            if len(sec):
                line += f" · security best {sec.max():.3g}, median {np.median(sec):.3g}"
            b = data.security
            what = b["material"] or f"{b['density']:g} g/cm³"
            line += (f"\n{b['mass_kg']:.3g} kg ({what}), {b['accel']:g} g, grip {b['grip_force']:g} N, "
                     f"friction {b['friction']:g}")
        run = f" · run {data.run_id} ({data.part_hash[:12]})" if data.run_id is not None else ""
        fig.suptitle(
            f"{data.part} · gripper {data.gripper} · ≥ {min_overlap:g} % overlap on both faces{run}\n"
            f"{line}", fontsize=11)
        if data.bodied or security:
            handles, labels = _legend_entries(axes.ravel()[:n])
        else:
            handles, labels = axes.ravel()[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
        height = fig.get_figheight()
        fig.tight_layout(rect=(0, legend_in / height, 1, 1 - title_in / height))
        fmt = out.rsplit(".", 1)[-1].lower() if "." in os.path.basename(out) else "png"
        if fmt not in fig.canvas.get_supported_filetypes():
            raise SettingsError(f"cannot draw a plot as .{fmt}", hint="use .png, .svg or .pdf")
        buf = io.BytesIO()
        fig.savefig(buf, dpi=dpi, format=fmt)
        write_atomic(out, buf.getvalue())
    finally:
        plt.close(fig)
    data.panels = panels
    return data


#: the order of the legend's entries for a gripper with a body
_LEGEND_ORDER = ("face A", "face B (projected)", "reachable at every angle", "reachable at some angles",
                 "grasp centres (colour: security)", "colliding at every angle", "centre of mass (seen in face A)",
                 "jaw ∩ face A", "jaw ∩ face B", "jaw footprint (tick: approach)")


def _legend_entries(axes) -> tuple[list, list]:
    """Legend handles and labels of all panels, each label once (a panel may lack some
    marker kinds or footprints), in :data:`_LEGEND_ORDER`."""
    got: dict[str, object] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            got.setdefault(lab, h)
    rank = {lab: i for i, lab in enumerate(_LEGEND_ORDER)}
    labels = sorted(got, key=lambda x: rank.get(x, len(rank)))
    return [got[x] for x in labels], labels


# --- the 3-D scene -------------------------------------------------------------------------


def plate(polygon: np.ndarray, normal: np.ndarray, thickness: float = PLATE_THICKNESS,
          gap: float = PLATE_GAP):
    """A thin prism on a planar polygon ``(m, 3)``: from ``gap`` to ``gap + thickness`` along
    ``normal``.  Returns ``(vertices, faces)`` wound outwards."""
    import manifold3d

    poly = np.asarray(polygon, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    u = poly[1] - poly[0]
    u -= (u @ n) * n
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    p2 = np.column_stack([(poly - poly[0]) @ u, (poly - poly[0]) @ v])
    if signed_area(p2) < 0:
        poly, p2 = poly[::-1].copy(), p2[::-1].copy()
    m = len(poly)
    tris = np.asarray(manifold3d.triangulate([p2]), dtype=np.int64).reshape(-1, 3)  # CCW
    bottom = poly + gap * n
    top = poly + (gap + thickness) * n
    verts = np.concatenate([bottom, top])
    faces = [tris[:, ::-1], tris + m]  # bottom faces -n, top faces +n
    i = np.arange(m)
    j = (i + 1) % m
    faces.append(np.column_stack([i, j, j + m]))
    faces.append(np.column_stack([i, j + m, i + m]))
    return verts, np.concatenate(faces)


def _colour(k: int, n: int) -> list[int]:
    """A colour per grasp rank: from green (best) through yellow to magenta."""
    import colorsys

    h = 0.33 - 0.5 * (k / max(n - 1, 1))
    r, g, b = colorsys.hsv_to_rgb(h % 1.0, 0.85, 0.95)
    return [int(255 * r), int(255 * g), int(255 * b), 255]


def prism(corners: np.ndarray):
    """A closed mesh of one body volume from its corners ``(2m, 3)`` (the convex footprint
    at ``y_lo``, then at ``y_hi``: :meth:`gripdb.body.Volume.corners`), vertices kept in
    that order.  Returns ``(vertices, faces)`` wound outwards."""
    c = np.asarray(corners, dtype=np.float64)
    m = len(c) // 2
    i = np.arange(1, m - 1)
    fan = np.column_stack([np.zeros(m - 2, dtype=np.int64), i, i + 1])
    i = np.arange(m)
    j = (i + 1) % m
    # a counter-clockwise (u, v) footprint maps to x-z with its normal along -y: the y_lo
    # cap as is, the y_hi cap reversed; the sides follow
    faces = np.concatenate([fan, fan[:, ::-1] + m, np.column_stack([i, j + m, j]),
                            np.column_stack([i, i + m, j + m])])
    return c, faces


def body_vertices(body, jaw_a: np.ndarray, jaw_b: np.ndarray, grasp: dict,
                  opening_max: float) -> list[np.ndarray]:
    """The corners of the body's volumes (finger A's and finger B's sweeps from pre-grasp
    to contact, the palm) at one query record, in the part's frame: a list of ``(2m, 3)``."""
    placed = body.placed_corners(jaw_a, jaw_b, np.asarray(grasp["pose"], dtype=np.float64)[None],
                                 [float(grasp["width"])], opening_max)
    return [v[0] for v in placed]


def build_scene(store, part: str, gripper: str, grasps: list[dict], min_overlap: float = 100.0,
                body: bool = False, select: dict | None = None):
    """The part's mesh (geometry ``part``) and, for each of ``grasps`` (query records,
    best first), plates ``grasp_<k>_a`` and ``grasp_<k>_b`` on its two contact polygons;
    with ``body``, also ``grasp_<k>_body``: the gripper's volumes (:func:`body_vertices`)
    as one semi-transparent mesh."""
    import trimesh

    from .body import GripperBody

    with store.read() as s:
        answering = reads.answering_runs(s, part, gripper, **(select or {}))
        reads.check_threshold(answering, min_overlap)
        a = answering[-1]
        vertices, faces = repo.mesh_from_blob(reads.part_mesh(s, a.part.id))
        grip = a.gripper
        if body and grip.body is None:
            raise SettingsError(f"gripper {grip.name!r} has no body to draw",
                                hint="drop --body, or give the gripper fingers and a palm")
        gbody = GripperBody.from_definition(grip.body) if body else None
        jaw_a = np.asarray(grip.jaw_a, dtype=np.float64)
        jaw_b = jaw_a if grip.jaw_b is None else np.asarray(grip.jaw_b, dtype=np.float64)
        opening_max = float(grip.opening_max)
    scene = trimesh.Scene()
    solid = trimesh.Trimesh(vertices, faces, process=False)
    solid.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        name="part", baseColorFactor=[190, 195, 205, 255], metallicFactor=0.1, roughnessFactor=0.7,
        doubleSided=True))
    scene.add_geometry(solid, geom_name="part", node_name="part")
    for k, g in enumerate(grasps):
        y = np.asarray(g["pose"], dtype=np.float64)[:3, 1]  # closing direction of finger A
        colour = _colour(k, len(grasps))
        for side, poly, outward in (("a", g["contact_a"], -y), ("b", g["contact_b"], y)):
            v, f = plate(np.asarray(poly), outward)
            mesh = trimesh.Trimesh(v, f, process=False)
            mesh.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
                name=f"grasp_{k}", baseColorFactor=colour, metallicFactor=0.0, roughnessFactor=0.6))
            name = f"grasp_{k}_{side}"
            scene.add_geometry(mesh, geom_name=name, node_name=name)
        if gbody is not None:
            vs, fs, n = [], [], 0
            for corners in body_vertices(gbody, jaw_a, jaw_b, g, opening_max):
                v, f = prism(corners)
                vs.append(v)
                fs.append(f + n)
                n += len(v)
            mesh = trimesh.Trimesh(np.concatenate(vs), np.concatenate(fs), process=False)
            mesh.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
                name=f"grasp_{k}_body", baseColorFactor=colour[:3] + [BODY_ALPHA], metallicFactor=0.0,
                roughnessFactor=0.8, alphaMode="BLEND", doubleSided=True))
            name = f"grasp_{k}_body"
            scene.add_geometry(mesh, geom_name=name, node_name=name)
    return scene


def export_scene(store, part: str, gripper: str, out: str, grasps: list[dict],
                 min_overlap: float = 100.0, body: bool = False, select: dict | None = None) -> list[dict]:
    """Write :func:`build_scene` (``grasps`` in mm, as a query gives them by default) to
    ``out`` in metres, as glTF means: ``.glb`` (binary glTF) or ``.html`` (trimesh's
    three.js viewer, with three.js and the scene inlined: no network needed)."""
    ext = out.rsplit(".", 1)[-1].lower() if "." in out else ""
    if ext not in ("glb", "html"):
        raise SettingsError(f"cannot write a scene as {ext or 'a file without extension'!r}",
                            hint="use .glb or .html")
    scene = build_scene(store, part, gripper, grasps, min_overlap, body=body, select=select)
    scene = scene.scaled(1e-3)  # mm to m: glTF's unit is the metre
    if ext == "glb":
        write_atomic(out, scene.export(file_type="glb"))
    else:
        from trimesh.viewer import scene_to_html

        write_atomic(out, scene_to_html(scene))
    return grasps
