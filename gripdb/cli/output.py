"""What the commands print: tables, JSON, CSV, a progress bar, and the one-line errors."""

from __future__ import annotations

import csv
import io
import json
import os
import sys

import click

from ..records import csv_chunks, grasps_csv
from ..tables import printable, render_table

__all__ = ["format_option", "render_table", "echo_json", "emit", "grasps_csv", "print_grippers", "answered_by",
           "run_options", "security_options", "write_grasps", "binary_stdout", "Progress", "err", "note", "flag_for", "tol_text"]


def format_option(*choices: str):
    """``--format`` with the given choices, the first being the default."""
    return click.option("--format", "fmt", type=click.Choice(choices), default=choices[0],
                        show_default=True, help="Output format.")


def run_options(f):
    """``--run``, ``--distance``, ``--rotations``: which stored run answers."""
    f = click.option("--rotations", type=click.IntRange(min=1), default=None,
                     help="Answer from the newest run with this many rotations.")(f)
    f = click.option("--distance", type=click.FloatRange(min=0, min_open=True), default=None,
                     help="Answer from the newest run with this grid step (mm).")(f)
    return click.option("--run", type=click.IntRange(min=1), default=None, metavar="ID",
                        help="Answer from this run ('gripdb runs' lists them).")(f)


def security_options(f):
    """``--min-security``, ``--accel``, ``--grip-force``, ``--friction``: grasp security
    (docs/design.md, "Grasp security")."""
    f = click.option("--friction", type=float, default=None, metavar="MU",
                     help="Pad friction for the security, instead of the gripper's.")(f)
    f = click.option("--grip-force", type=float, default=None, metavar="N",
                     help="Grip force per finger for the security, instead of the gripper's.")(f)
    f = click.option("--accel", type=float, default=2.0, show_default=True, metavar="G",
                     help="Security against the part's weight times this (robot motion).")(f)
    return click.option("--min-security", type=float, default=None, metavar="S",
                        help="Only grasps whose security is at least S (1 holds, with no margin).")(f)


def echo_json(obj) -> None:
    click.echo(json.dumps(obj, indent=2))


def emit(fmt: str, doc: dict, rows: list[dict], columns: list[str]) -> None:
    """``doc`` as JSON when ``fmt`` is ``json``; else ``rows``' ``columns`` as CSV (``csv``)
    or as a table."""
    if fmt == "json":
        echo_json(doc)
    elif fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow(["" if r.get(c) is None else r.get(c) for c in columns])
        click.echo(buf.getvalue(), nl=False)
    else:
        click.echo(render_table(rows, columns))


def err(msg: str) -> None:
    """One line on stderr: names in it are escaped (:func:`gripdb.tables.printable`)."""
    click.echo(f"error: {printable(msg)}", err=True)


def note(msg: str) -> None:
    """A note or warning line on stderr, escaped like :func:`err`'s."""
    click.echo(printable(msg), err=True)


def tol_text(contact_tol: float | None) -> str:
    """A run's contact tolerance for a table: ``0.001 mm``, or ``1e-06 pp`` for a run
    stored before the tolerance was kept (judged with a fixed allowance)."""
    return "1e-06 pp" if contact_tol is None else f"{contact_tol:.3g} mm"


def flag_for(field: str | None) -> str | None:
    """The command-line flag of a library setting (``store_min_overlap`` →
    ``--store-min-overlap``)."""
    return None if not field else "--" + field.replace("_", "-")


def answered_by(answer, count: int | None = None) -> str:
    """The stderr line saying which runs answered a query (``count`` grasps, default
    ``len(answer)``)."""
    runs = answer.runs
    count = len(answer) if count is None else count
    if len(runs) == 1:
        return f"{count} grasps from {runs[0].describe()}"
    return f"{count} grasps from {len(runs)} runs ({', '.join(str(r.run_id) for r in runs)}; 'gripdb runs' lists them)"


def write_grasps(fmt: str, stream, write, binary: bool = False, beside: bool = False) -> int:
    """A query's :class:`~gripdb.answers.GraspStream` as ``json`` (DESIGN's document:
    ``count``, ``units``, ``runs`` first, then one grasp a line), ``jsonl`` (one record a
    line) or ``csv``, given to ``write`` a chunk at a time (memory stays bounded): as text,
    or with ``binary`` as UTF-8 bytes (no decoding on the way to a binary stdout).
    With ``beside``, JSON and JSONL of a large answer are made partly in a process beside
    this one (:meth:`~gripdb.answers.GraspStream.json_blocks`).  Returns how many grasps
    were written."""
    out = write if binary else (lambda data: write(data.decode() if isinstance(data, bytes) else data))
    n = 0
    if fmt == "json":
        head = json.dumps({"count": stream.count, "units": stream.units,
                           "runs": [r.to_dict() for r in stream.runs]}, indent=2)
        out((head[:-2] + ',\n  "grasps": [').encode())
        sep = b"\n    "
        # (a record's JSON holds no newline but its end: orjson escapes one in a string)
        for block, k in stream.json_blocks(beside=beside):
            out(sep + block[:-1].replace(b"\n", b",\n    "))
            sep, n = b",\n    ", n + k
        out(b"\n  ]\n}\n" if n else b"]\n}\n")
    elif fmt == "jsonl":
        for block, k in stream.json_blocks(beside=beside):
            out(block)
            n += k
    elif fmt == "csv":
        for text, k in csv_chunks(stream.dict_chunks()):
            out(text.encode() if binary else text)
            n += k
    else:
        raise ValueError(f"no streamed format {fmt!r}")
    return n


def binary_stdout():
    """A writer of bytes to standard output: its binary buffer (what ``click.echo`` does
    with bytes), without decoding them or looking for colour codes in every chunk."""
    buffer = getattr(sys.stdout, "buffer", None)
    if buffer is None:  # a standard output with no bytes under it (a StringIO): as text
        return lambda data: click.echo(data.decode(), nl=False)
    sys.stdout.flush()  # what was written as text goes first
    return buffer.write


def print_grippers(obj, fmt: str) -> None:
    """``gripdb grippers`` and ``gripdb gripper list``."""
    from ..store.grippers import list_all_grippers

    rows = list_all_grippers(obj.reader)
    emit(fmt, {"grippers": rows}, rows, ["name", "opening_min", "opening_max", "jaw_a_area",
                                         "symmetric", "plugin", "description"])


class Progress:
    """A one-line progress bar on stderr (never stdout), only when stderr is a terminal."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self._shown = False

    def for_part(self, path: str, k: int, n: int):
        """The callback for one part's face pairs."""
        name = printable(os.path.basename(path))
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
