"""The paper's Table 2 for gripdb's clipping backends, measured side by side.

Every backend clips the same placements of the same parts in one process.  Backends marked
``slow`` (the references: Weiler–Atherton, triangle–triangle) are timed on a stated random
subset of each pair's placements; the others on all of them.  Stability is the share of
clipped positions whose area matches the exact reference within 1e-6 of the jaw's area; the
reference is shapely when it is installed (the dev extra), else the ``vatti`` backend
(integer-exact Clipper), and the table says which.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from .errors import InputError
from .geometry import place_many, signed_area

TOL = 1e-6  # of the jaw's area


def best_time(fn, repeat: int):
    """``(seconds, result)`` of the fastest of ``repeat`` calls of ``fn()`` (the bench
    scripts' timer)."""
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def default_parts() -> list[str]:
    for root in (Path.cwd(), Path(__file__).resolve().parent.parent):
        found = sorted((root / "samples").glob("object_*.stl"))
        if found:
            return [str(p) for p in found]
    raise InputError("no sample objects found", hint="name the parts: gripdb bench PART...")


def _reference():
    try:
        import shapely
    except ImportError:
        return "vatti", None

    def areas(region, jaw, placements):
        outers = [shapely.Polygon(r) for r in region.rings if signed_area(r) > 0]
        holes = [shapely.Polygon(r) for r in region.rings if signed_area(r) < 0]
        poly = shapely.union_all(outers).difference(shapely.union_all(holes))
        jaws = shapely.polygons(place_many(jaw, placements))
        return shapely.area(shapely.intersection(poly, jaws))

    return "shapely", areas


def run_bench(parts=None, backends=None, gripper="jaw-20x30", subset=300, repeat=3, seed=0,
              distance=5.0, rotations=6) -> list[dict]:
    from .mesh import load_part, part_name
    from .pipeline import analyse_part
    from .placement import orientations, pair_job
    from .plugins import get_registry
    from .settings import RunSettings

    reg = get_registry()
    grip = reg.get("gripper", gripper)
    names = backends or [e.name for e in reg.all("backend")]
    bes = [reg.get("backend", n) for n in names]
    ref_name, ref = _reference()
    if ref is None:
        ref = reg.get("backend", "vatti").overlap_areas
    settings = RunSettings(distance=distance, rotations=rotations)
    jaw_a, jaw_b = grip.jaw_a, grip.finger_b
    area_a, area_b = signed_area(jaw_a), signed_area(jaw_b)
    rng = np.random.default_rng(seed)
    rows = []
    for path in parts or default_parts():
        geom = analyse_part(load_part(path), reg)
        jobs = [pair_job(geom, p, rev, settings) for p, rev in orientations(geom, grip)]
        potential = sum(len(j.placements) for j in jobs)
        subsets = [
            j.placements if len(j.placements) <= subset
            else j.placements[np.sort(rng.choice(len(j.placements), subset, replace=False))]
            for j in jobs
        ]
        refs = [(ref(j.region_a, jaw_a, pl), ref(j.region_b, jaw_b, pl)) for j, pl in zip(jobs, subsets, strict=True)]
        full_refs = None
        for be in bes:
            reason = be.unavailable_reason()
            if reason:
                rows.append({"object": part_name(path), "backend": be.name, "potential": potential,
                             "suitable": None, "us_per_position": None, "stability": None,
                             "measured": 0, "reference": ref_name, "unavailable": reason})
                continue
            slow = getattr(be, "slow", False)
            use = subsets if slow else [j.placements for j in jobs]
            if not slow and full_refs is None:
                full_refs = [(ref(j.region_a, jaw_a, j.placements), ref(j.region_b, jaw_b, j.placements)) for j in jobs]
            want = refs if slow else full_refs
            best = np.inf
            got = None
            # best of `repeat` runs, and of as many more as fit in 0.3 s: a backend that
            # takes 2 ms is otherwise timed by a handful of samples of a noisy machine
            runs, spent = 0, 0.0
            while runs < max(1, repeat if not slow else 1) or (not slow and spent < 0.3 and runs < 200):
                t0 = time.perf_counter()
                got = [(be.overlap_areas(j.region_a, jaw_a, pl), be.overlap_areas(j.region_b, jaw_b, pl))
                       for j, pl in zip(jobs, use, strict=True)]
                dt = time.perf_counter() - t0
                best, spent, runs = min(best, dt), spent + dt, runs + 1
            n = 2 * sum(len(pl) for pl in use)
            ok = sum(int((np.abs(ga - wa) <= TOL * area_a).sum() + (np.abs(gb - wb) <= TOL * area_b).sum())
                     for (ga, gb), (wa, wb) in zip(got, want, strict=True))
            suitable = sum(int(((ga >= area_a * (1 - 1e-8)) & (gb >= area_b * (1 - 1e-8))).sum()) for ga, gb in got)
            rows.append({
                "object": part_name(path), "backend": be.name, "potential": potential,
                "suitable": None if slow and any(len(pl) < len(j.placements) for j, pl in zip(jobs, use, strict=True)) else suitable,
                "us_per_position": float(f"{1e6 * best / max(n, 1):.4g}"),
                "stability": round(100.0 * ok / max(n, 1), 2),
                "measured": n, "reference": ref_name,
            })
    _ratios(rows)
    return rows


def _ratios(rows: list[dict]) -> None:
    """``vatti_ratio``, ``manifold_ratio``: how many times faster than that backend per
    position, same object and placements."""
    for ref in ("vatti", "manifold"):
        base = {r["object"]: r["us_per_position"] for r in rows if r["backend"] == ref and r["us_per_position"]}
        for r in rows:
            b = base.get(r["object"])
            r[f"{ref}_ratio"] = round(b / r["us_per_position"], 2) if b and r["us_per_position"] else None


def ingest_memory(paths: list[str], distances=(5.0, 1.0), gripper: str = "jaw-20x30") -> list[dict]:
    """Whole ingests, each in a child process with its own empty database: wall time and
    that process's peak resident memory (the bench process's own peak mixes every
    measurement it made).  One row per part × grid step."""
    import json
    import os
    import subprocess
    import sys
    import tempfile

    rows = []
    for path in paths:
        for d in distances:
            with tempfile.TemporaryDirectory() as tmp:
                db = os.path.join(tmp, "bench.sqlite")
                # isolated (-I: no working folder, PYTHONPATH or user site on the path) and
                # run in the empty temporary folder: no code from where bench was started
                # (the part's path made absolute: the child runs in another folder)
                cmd = [sys.executable, "-I", "-m", "gripdb", "--quiet", "--db", db, "ingest", os.path.abspath(path),
                       "-g", gripper, "--distance", str(d), "--jobs", "1", "--format", "json"]
                out_path, err_path = os.path.join(tmp, "out"), os.path.join(tmp, "err")
                t0 = time.perf_counter()
                with open(out_path, "w") as out_f, open(err_path, "w") as err_f:
                    proc = subprocess.Popen(cmd, stdout=out_f, stderr=err_f, cwd=tmp)
                    status, peak_mb = _wait_with_peak(proc.pid)
                seconds = time.perf_counter() - t0
                proc.returncode = os.waitstatus_to_exitcode(status)
                with open(out_path) as f:
                    out = f.read()
                with open(err_path) as f:
                    err = f.read()
                if proc.returncode != 0:
                    said = (err.strip() or out.strip()).splitlines()[-1:] or [f"exit {proc.returncode}"]
                    said = said[0].removeprefix("error: ").removeprefix(f"{os.path.abspath(path)}: ")
                    raise InputError(f"ingest failed: {said}", path=path)
                rep = json.loads(out)["parts"][0]
                rows.append({"part": rep["part"], "distance mm": d, "potential": rep["potential"],
                             "stored": rep["stored"], "seconds": round(seconds, 2),
                             "peak RSS MB": round(peak_mb, 1)})
    return rows


def _wait_with_peak(pid: int) -> tuple[int, float]:
    """Wait for child ``pid``: its wait status and its own peak resident memory in MB.

    The peak is the child's ``VmHWM`` read from /proc every 10 ms (the last reading before
    it exits), not wait4's ``ru_maxrss``: Linux folds into that the memory of the process
    that started the child, as it was at the fork (the bench process itself, after its
    clipping measurements), so a small ingest read as large as the bench.  Where /proc has
    no VmHWM (not Linux), ``ru_maxrss`` it is (KiB on Linux, bytes on macOS)."""
    import os
    import sys

    peak = None
    path = f"/proc/{pid}/status"
    while True:
        done, status, usage = os.wait4(pid, os.WNOHANG)
        if done:
            if peak is None:
                peak = usage.ru_maxrss / (1024 * 1024 if sys.platform == "darwin" else 1024)
            return status, peak
        try:
            with open(path) as fh:
                for line in fh:
                    if line.startswith("VmHWM:"):
                        peak = max(peak or 0.0, int(line.split()[1]) / 1024)
                        break
        except OSError:
            pass
        time.sleep(0.01)


def peak_rss_mb() -> float:
    """This process's peak resident memory so far, in MB (Linux reports KiB)."""
    import resource

    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)


def render(rows: list[dict]) -> str:
    from .tables import render_table

    shown = []
    for r in rows:
        shown.append({**r, "suitable": "-" if r["suitable"] is None else r["suitable"],
                      "us_per_position": r.get("unavailable") and "unavailable" or r["us_per_position"],
                      "stability %": r["stability"], "x vatti": r["vatti_ratio"],
                      "x manifold": r["manifold_ratio"]})
    ref = rows[0]["reference"] if rows else "?"
    table = render_table(shown, ["object", "backend", "potential", "suitable", "us_per_position",
                                 "x vatti", "x manifold", "stability %", "measured"])
    return (table + f"\n\nreference for stability: {ref}; 'measured' counts clipped positions "
            "(face A and face B each); slow backends use a random subset, their 'suitable' is then '-'"
            f"\npeak resident memory: {peak_rss_mb()} MB")
