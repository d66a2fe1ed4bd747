"""The ``gripdb`` command line: parses options, calls :mod:`gripdb.api`, prints.

Errors gripdb expects (:class:`gripdb.errors.GripdbError`) become one line on stderr and a
non-zero exit code; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import csv
import io
import json
import os
import sys

import click

from . import __version__
from .errors import EXIT_INPUT, EXIT_INTERNAL, GripdbError, SettingsError


class Context:
    def __init__(self, db: str | None, debug: bool, quiet: bool):
        self.db_url = db
        self.debug = debug
        self.quiet = quiet
        self._store = None

    @property
    def store(self):
        if self._store is None:
            from .store import open_store

            self._store = open_store(self.db_url)
        return self._store

    def close(self):
        if self._store is not None:
            self._store.dispose()


def format_option(*choices: str):
    """``--format`` with the given choices, the first being the default."""
    return click.option("--format", "fmt", type=click.Choice(choices), default=choices[0],
                        show_default=True, help="Output format.")


def render_table(rows: list[dict], columns: list[str]) -> str:
    if not rows:
        return "(none)"
    cells = [[_cell(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    out = ["  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)).rstrip()]
    out.append("  ".join("-" * w for w in widths))
    for row in cells:
        out.append("  ".join(v.rjust(w) if _numeric(v) else v.ljust(w)
                             for v, w in zip(row, widths, strict=True)).rstrip())
    return "\n".join(out)


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.3f}".rstrip("0").rstrip(".") if abs(v) < 1e6 else f"{v:.4g}"
    return "" if v is None else str(v)


def _numeric(v: str) -> bool:
    try:
        float(v)
        return True
    except ValueError:
        return False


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


def echo_json(obj) -> None:
    click.echo(json.dumps(obj, indent=2))


def _err(msg: str) -> None:
    click.echo(f"error: {msg}", err=True)


class GripdbGroup(click.Group):
    """Turns gripdb's own errors into one line on stderr and their exit code."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except GripdbError as exc:
            if ctx.obj is not None and ctx.obj.debug:
                raise
            _err(exc.one_line())
            ctx.exit(exc.exit_code)


def make_cli() -> click.Group:
    @click.group(cls=GripdbGroup, context_settings={"help_option_names": ["-h", "--help"]})
    @click.option("--db", envvar="GRIPDB_DATABASE", default=None, metavar="URL",
                  help="Database URL or SQLite file [default: ./gripdb.sqlite; env GRIPDB_DATABASE].")
    @click.option("--debug", is_flag=True, help="Show tracebacks.")
    @click.option("--quiet", "-q", is_flag=True, help="No progress or notes on stderr.")
    @click.version_option(__version__, prog_name="gripdb")
    @click.pass_context
    def cli(ctx, db, debug, quiet):
        """Area-contact grasps for parallel-jaw grippers, computed once and queried fast."""
        ctx.obj = Context(db, debug, quiet)
        ctx.call_on_close(ctx.obj.close)

    @cli.command()
    @click.argument("parts", nargs=-1, required=True, type=click.Path(dir_okay=False))
    @click.option("--gripper", "-g", required=True, help="Gripper name (see 'gripdb grippers').")
    @click.option("--distance", type=float, default=5.0, show_default=True, help="Grid step in mm.")
    @click.option("--rotations", type=int, default=6, show_default=True, help="Jaw angles per grid point (every 360/N degrees).")
    @click.option("--store-min-overlap", type=float, default=50.0, show_default=True,
                  help="Keep candidates whose overlap on both faces is at least this percentage.")
    @click.option("--backend", default="fast", show_default=True, help="Clipping backend (see 'gripdb plugins').")
    @click.option("--units", default="mm", show_default=True, help="Units of the mesh files: mm, cm, m, in.")
    @click.option("--force", is_flag=True, help="Recompute and replace a stored run.")
    @click.option("--jobs", "-j", type=int, default=None,
                  help="Processes: several parts run side by side, a single part's face pairs are spread [default: all cores].")
    @format_option("table", "json")
    @click.pass_obj
    def ingest(obj: Context, parts, gripper, distance, rotations, store_min_overlap, backend, units, force, jobs, fmt):
        """Compute and store the grasp sets of PARTS for one gripper."""
        from . import api
        from .pipeline import RunSettings

        settings = RunSettings(distance=distance, rotations=rotations, store_min_overlap=store_min_overlap)
        settings.validate()
        if jobs is None:
            jobs = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        if jobs < 1:
            raise SettingsError(f"--jobs must be >= 1, got {jobs}")
        from .mesh import UNITS
        from .plugins import get_registry

        if units not in UNITS:
            raise SettingsError(f"--units {units!r} is unknown", hint="use one of " + ", ".join(UNITS))

        reg = get_registry()
        api.resolve_gripper(obj.store, gripper, reg)  # fail before any work on an unknown name
        reg.get("backend", backend)
        reports, failed = {}, []
        bar = Progress(enabled=not obj.quiet and sys.stderr.isatty())
        # several parts with jobs > 1: whole parts over the processes, each then on one;
        # otherwise parts in turn, each one's face pairs over the processes
        outcomes = api.ingest_many(
            obj.store, list(parts), gripper, run=settings, backend=backend, units=units,
            force=force, registry=reg, jobs=jobs,
            progress=bar.for_parts(len(parts)) if len(parts) > 1 and jobs > 1 else None,
            pair_progress=lambda k, path: bar.for_part(path, k, len(parts)))
        for k, path, got in outcomes:
            if isinstance(got, GripdbError):
                bar.done()
                if got.path is None:
                    got.path = path
                if obj.debug or got.exit_code != EXIT_INPUT:
                    outcomes.close()
                    raise got  # a database or settings problem stops the batch (the group prints it)
                _err(got.one_line())
                failed.append(path)
                continue
            if got.warnings and not obj.quiet:
                bar.done()
                for w in got.warnings:
                    click.echo(f"warning: {path}: {w}", err=True)
            reports[k] = got
        bar.done()
        reports = [reports[k] for k in sorted(reports)]
        rows = [
            {"part": r.name, "faces": r.faces, "surfaces": r.surfaces, "pairs": r.pairs,
             "potential": r.potential, "suitable": r.suitable, "stored": r.stored,
             "seconds": round(r.seconds, 3), "status": r.status,
             "reused": (f"faces, pairs (saved {r.saved_seconds:.2f} s)" if r.reused_analysis else "-")}
            for r in reports
        ]
        if fmt == "json":
            echo_json({"parts": rows, "failed": failed})
        else:
            click.echo(render_table(rows, ["part", "faces", "surfaces", "pairs", "potential",
                                           "suitable", "stored", "seconds", "status", "reused"]))
            if failed and len(parts) > 1:
                click.echo(f"{len(failed)} of {len(parts)} parts failed: " + ", ".join(failed), err=True)
        if failed:
            sys.exit(EXIT_INPUT)

    @cli.command()
    @click.option("--part", "-p", default=None, help="Part name (file name without extension).")
    @click.option("--gripper", "-g", default=None, help="Gripper name.")
    @click.option("--min-overlap", type=float, default=100.0, show_default=True,
                  help="Overlap on both faces, percent of the jaw.")
    @click.option("--spacing", type=float, default=None, help="Minimum distance between grasp centres of one pair (mm).")
    @click.option("--rotations-per-point", type=int, default=None, help="At most N grasps at one centre.")
    @click.option("--max-points", type=int, default=None, help="At most N grasps per face pair.")
    @click.option("--order", type=click.Choice(["best", "pair", "width"]), default="best", show_default=True,
                  help="Sort the kept grasps: best overlap first, by face pair and position, or narrowest first.")
    @click.option("--limit", type=int, default=None, help="At most N grasps in all.")
    @format_option("table", "json", "csv")
    @click.pass_obj
    def query(obj: Context, part, gripper, min_overlap, spacing, rotations_per_point, max_points, order, limit, fmt):
        """Grasps from the database, best first (no geometry is recomputed)."""
        from . import api

        grasps = api.query(
            obj.store, part=part, gripper=gripper, min_overlap=min_overlap, limit=limit,
            filters={"spacing": spacing, "rotations-per-point": rotations_per_point,
                     "max-points": max_points},
            order=order,
        )
        if fmt == "json":
            echo_json({"count": len(grasps), "grasps": grasps})
        elif fmt == "csv":
            click.echo(grasps_csv(grasps), nl=False)
        else:
            click.echo(render_table(grasps, ["part", "gripper", "pair", "face_a", "face_b", "x", "y",
                                             "angle_deg", "overlap_a", "overlap_b", "width"]))
            if not obj.quiet:
                click.echo(f"{len(grasps)} grasps", err=True)

    @cli.command()
    @format_option("table", "json")
    @click.pass_obj
    def parts(obj: Context, fmt):
        """The stored parts, each once."""
        from .listing import list_parts

        rows = list_parts(obj.store)
        if fmt == "json":
            echo_json({"parts": rows})
        else:
            table = [{**r, "runs": len(r["runs"]),
                      "grippers": ", ".join(sorted({x["gripper"] for x in r["runs"]}))} for r in rows]
            click.echo(render_table(table, ["name", "units", "triangles", "runs", "grippers", "content_hash"]))

    @cli.command()
    @format_option("table", "json")
    @click.pass_obj
    def grippers(obj: Context, fmt):
        """The grippers gripdb knows: built-in, from plugins, and added to the database."""
        print_grippers(obj, fmt)

    @cli.command()
    @format_option("table", "json")
    def plugins(fmt):
        """The stages in use and the plugins that provide them."""
        from .listing import list_stages

        rows = list_stages()
        if fmt == "json":
            echo_json({"stages": rows})
        else:
            click.echo(render_table(rows, ["kind", "name", "plugin", "available", "description"]))

    from .cli_bench import add_commands as add_bench_commands
    from .cli_gripper import add_commands as add_gripper_commands
    from .cli_store import add_commands as add_store_commands
    from .cli_viz import add_commands

    add_commands(cli)
    add_bench_commands(cli)
    add_store_commands(cli)
    add_gripper_commands(cli)
    return cli


def print_grippers(obj: Context, fmt: str) -> None:
    """``gripdb grippers`` and ``gripdb gripper list``."""
    from .grippers import list_all_grippers

    rows = list_all_grippers(obj.store)
    if fmt == "json":
        echo_json({"grippers": rows})
    else:
        click.echo(render_table(rows, ["name", "opening_min", "opening_max", "jaw_a_area",
                                       "symmetric", "plugin", "description"]))


def grasps_csv(grasps: list[dict]) -> str:
    cols = ["part", "gripper", "pair", "face_a", "face_b", "x", "y", "angle_deg", "overlap_a",
            "overlap_b", "width", "px", "py", "pz", "qx", "qy", "qz", "qw"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for g in grasps:
        px, py, pz = g["position"]
        o = g["orientation"]
        w.writerow([g["part"], g["gripper"], g["pair"], g["face_a"], g["face_b"], g["x"], g["y"],
                    g["angle_deg"], g["overlap_a"], g["overlap_b"], g["width"], px, py, pz,
                    o["x"], o["y"], o["z"], o["w"]])
    return buf.getvalue()


cli = make_cli()


def main(argv=None) -> None:
    """Entry point: run the CLI, turning expected errors into one line on stderr."""
    debug = "--debug" in (argv if argv is not None else sys.argv[1:])
    try:
        rv = cli.main(args=argv, prog_name="gripdb", standalone_mode=False)
        # without standalone mode click returns ctx.exit()'s code instead of exiting
        sys.exit(rv if isinstance(rv, int) else 0)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except GripdbError as exc:
        if debug:
            raise
        _err(exc.one_line())
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        sys.exit(130)
    except Exception as exc:  # an unexpected failure: still one line unless --debug
        if debug:
            raise
        text = " ".join(str(exc).split())[:300]
        _err(f"internal error: {type(exc).__name__}: {text} (run with --debug for the traceback)")
        sys.exit(EXIT_INTERNAL)
