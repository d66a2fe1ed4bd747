"""What the commands print: tables, JSON, CSV, a progress bar, and the one-line errors."""

from __future__ import annotations

import csv
import io
import json
import os
import sys

import click

from ..tables import render_table

__all__ = ["format_option", "render_table", "echo_json", "emit", "grasps_csv", "print_grippers",
           "Progress", "err", "flag_for", "tol_text"]


def format_option(*choices: str):
    """``--format`` with the given choices, the first being the default."""
    return click.option("--format", "fmt", type=click.Choice(choices), default=choices[0],
                        show_default=True, help="Output format.")


def echo_json(obj) -> None:
    click.echo(json.dumps(obj, indent=2))


def emit(fmt: str, doc: dict, rows: list[dict], columns: list[str]) -> None:
    """``doc`` as JSON when ``fmt`` is ``json``, else ``rows`` as a table of ``columns``."""
    if fmt == "json":
        echo_json(doc)
    else:
        click.echo(render_table(rows, columns))


def err(msg: str) -> None:
    click.echo(f"error: {msg}", err=True)


def tol_text(contact_tol: float | None) -> str:
    """A run's contact tolerance for a table: ``0.001 mm``, or ``1e-06 pp`` for a run
    stored before the tolerance was kept (judged with a fixed allowance)."""
    return "1e-06 pp" if contact_tol is None else f"{contact_tol:.3g} mm"


def flag_for(field: str | None) -> str | None:
    """The command-line flag of a library setting (``store_min_overlap`` →
    ``--store-min-overlap``)."""
    return None if not field else "--" + field.replace("_", "-")


#: the CSV columns of a grasp record
CSV_COLUMNS = ["part", "gripper", "pair", "face_a", "face_b", "x", "y", "angle_deg", "overlap_a",
               "overlap_b", "width", "px", "py", "pz", "qx", "qy", "qz", "qw", "collision_free"]


def grasps_csv(grasps: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for g in grasps:
        px, py, pz = g["position"]
        o = g["orientation"]
        w.writerow([g["part"], g["gripper"], g["pair"], g["face_a"], g["face_b"], g["x"], g["y"],
                    g["angle_deg"], g["overlap_a"], g["overlap_b"], g["width"], px, py, pz,
                    o["x"], o["y"], o["z"], o["w"],
                    "" if g.get("collision_free") is None else str(g["collision_free"]).lower()])
    return buf.getvalue()


def print_grippers(obj, fmt: str) -> None:
    """``gripdb grippers`` and ``gripdb gripper list``."""
    from ..store.grippers import list_all_grippers

    rows = list_all_grippers(obj.store)
    emit(fmt, {"grippers": rows}, rows, ["name", "opening_min", "opening_max", "jaw_a_area",
                                         "symmetric", "plugin", "description"])


class Progress:
    """A one-line progress bar on stderr (never stdout), only when stderr is a terminal."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self._shown = False

    def for_part(self, path: str, k: int, n: int):
        """The callback for one part's face pairs."""
        name = os.path.basename(path)
        return self._callback(f"[{k + 1}/{n}] {name[:30]:<30} ", "pairs")

    def for_parts(self, n: int):
        """The callback for parts done, when parts run side by side."""
        return self._callback("", "parts")

    def _callback(self, label: str, unit: str):
        if not self.enabled:
            return None

        def show(done: int, total: int) -> None:
            width = 30
            filled = int(width * done / total) if total else width
            sys.stderr.write(f"\r{label}[{'#' * filled}{'.' * (width - filled)}] {done}/{total} {unit}")
            sys.stderr.flush()
            self._shown = True

        return show

    def done(self) -> None:
        if self._shown:
            sys.stderr.write("\r\033[K")
            sys.stderr.flush()
            self._shown = False
