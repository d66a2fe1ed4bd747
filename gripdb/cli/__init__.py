"""The ``gripdb`` command line: parses options, calls :mod:`gripdb.api`, prints
(:mod:`.output`); the command groups live beside it (:mod:`.bench`, :mod:`.gripper`,
:mod:`.store`, :mod:`.viz`).

Errors gripdb expects (:class:`gripdb.errors.GripdbError`) become one line on stderr and a
non-zero exit code; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import sys

import click

from ..errors import EXIT_CONFLICT, EXIT_INPUT, EXIT_INTERNAL, GripdbError, SettingsError
from .checks import positive_count, positive_length
from .output import (
    Progress,
    answered_by,
    binary_stdout,
    emit,
    err,
    flag_for,
    format_option,
    note,
    print_grippers,
    run_options,
    security_options,
    tol_text,
    write_grasps,
)
from .output import render_table as render_table

#: the columns of ``gripdb query``'s table
GRASP_TABLE = ["grasp_id", "part", "gripper", "pair", "face_a", "face_b", "x", "y", "angle_deg",
               "overlap_a", "overlap_b", "width", "collision_free", "security"]


class Context:
    def __init__(self, db: str | None, debug: bool, quiet: bool, init: bool = False):
        self.db_url = db
        self.debug = debug
        self.quiet = quiet
        self.init = init
        self._store = None

    @property
    def store(self):
        """The database for a command that writes (created and migrated as needed)."""
        if self._store is None or self._store.readonly:
            from ..store import open_store

            if self._store is not None:
                self._store.dispose()
            self._store = open_store(self.db_url, init=self.init)
        return self._store

    @property
    def reader(self):
        """The database for a command that only reads: opened read-only (``mode=ro``, no
        migration, nothing created), so it works on a read-only file or folder."""
        if self._store is None:
            from ..store import open_store

            self._store = open_store(self.db_url, readonly=True)
        return self._store

    def close(self):
        if self._store is not None:
            self._store.dispose()


def one_line(exc: GripdbError) -> str:
    """The error's line, naming the flag of the setting it is about."""
    text = exc.one_line()
    flag = flag_for(exc.field)
    return f"{flag}: {text}" if flag and not text.startswith(flag) else text


class GripdbGroup(click.Group):
    """Turns gripdb's own errors into one line on stderr and their exit code."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except GripdbError as exc:
            if ctx.obj is not None and ctx.obj.debug:
                raise
            err(one_line(exc))
            ctx.exit(exc.exit_code)


def make_cli() -> click.Group:
    @click.group(cls=GripdbGroup, context_settings={"help_option_names": ["-h", "--help"]})
    @click.option("--db", envvar="GRIPDB_DATABASE", default=None, metavar="URL",
                  help="Database URL or SQLite file [default: ./gripdb.sqlite; env GRIPDB_DATABASE].")
    @click.option("--init", is_flag=True,
                  help="Add gripdb's tables to an existing SQLite file that holds other tables "
                       "(refused without it).")
    @click.option("--debug", is_flag=True, help="Show tracebacks.")
    @click.option("--quiet", "-q", is_flag=True, help="No progress or notes on stderr.")
    # the version is looked up (importlib.metadata) only when --version is given
    @click.version_option(None, "--version", package_name="gripdb", prog_name="gripdb")
    @click.pass_context
    def cli(ctx, db, init, debug, quiet):
        """Area-contact grasps for parallel-jaw grippers, computed once and queried fast."""
        ctx.obj = Context(db, debug, quiet, init)
        ctx.call_on_close(ctx.obj.close)

    @cli.command()
    # plain strings, checked per file by the ingest (a folder, FIFO or undecodable name
    # is that file's one-line failure, not click's usage error for the whole batch)
    @click.argument("parts", nargs=-1)
    @click.option("--gripper", "-g", default=None,
                  help="Gripper name (see 'gripdb grippers'); with --manifest, for rows that name none.")
    @click.option("--distance", type=float, default=5.0, show_default=True, help="Grid step in mm.")
    @click.option("--rotations", type=int, default=6, show_default=True, help="Jaw angles per grid point (every 360/N degrees).")
    @click.option("--store-min-overlap", type=float, default=50.0, show_default=True,
                  help="Keep candidates whose overlap on both faces is at least this percentage.")
    @click.option("--contact-tol", type=float, default=None, metavar="MM",
                  help="How far (mm) an edge may be from the jaw's and still count as full contact "
                       "[default: float32 rounding of the part's coordinates for binary STL, at least 0.001].")
    @click.option("--backend", default="fast", show_default=True, help="Clipping backend (see 'gripdb plugins').")
    @click.option("--units", default=None,
                  help="Units of the files: mm, cm, m, in [default: what a STEP file declares, mm for a mesh].")
    @click.option("--chord-tol", type=float, default=0.01, show_default=True, metavar="MM",
                  help="STEP: chord tolerance of curved edges and of the mesh.")
    @click.option("--merge", is_flag=True, help="STEP: the whole file as one part, not one per solid.")
    @click.option("--force", is_flag=True, help="Recompute and replace a stored run.")
    @click.option("--name", default=None, help="The part's name (one file only) [default: the file name without extension].")
    @click.option("--replace", is_flag=True,
                  help="A file whose content differs from the part stored under its name becomes the current version.")
    @click.option("--jobs", "-j", type=int, default=None,
                  help="Processes: several parts run side by side, a single part's face pairs are spread [default: all cores].")
    @click.option("--manifest", type=click.Path(dir_okay=False), default=None, metavar="CSV",
                  help="A catalogue: CSV with path, name, units, grippers (';'-separated), material columns.")
    @click.option("--executor", type=click.Choice(["processes", "dask"]), default="processes", show_default=True,
                  help="Where parts are computed: forked processes here, or Dask workers "
                       "(a LocalCluster of --jobs processes unless --scheduler).")
    @click.option("--scheduler", default=None, metavar="tcp://HOST:PORT",
                  help="An existing Dask scheduler to compute the parts on (implies --executor dask).")
    @click.option("--density", type=float, default=None, metavar="G_PER_CM3",
                  help="The parts' density, for grasp security [default: kept; steel, 7.85, if none].")
    @click.option("--material", default=None,
                  help="The parts' material instead of a density (see 'gripdb materials').")
    @format_option("table", "json")
    @click.pass_obj
    def ingest(obj: Context, parts, gripper, distance, rotations, store_min_overlap, contact_tol, backend, units,
               chord_tol, merge, force, name, replace, jobs, manifest, executor, scheduler, density, material,
               fmt):
        """Compute and store the grasp sets of PARTS (files, folders, patterns) or of a
        catalogue (--manifest), on this machine or on Dask workers (--executor dask).

        A part's name points at one version of it (its content and units): a different file
        under a stored name is refused (exit 6) unless --replace or --name."""
        from .. import api
        from ..mesh import shown_path
        from ..settings import IngestPlan, RunSettings

        if jobs is None:
            jobs = api.cpus()
        catalogue = manifest is not None or executor == "dask" or scheduler is not None
        if not parts and manifest is None:
            raise SettingsError("give PARTS (files, folders, patterns) or a manifest", field="manifest")
        if gripper is None and manifest is None:
            raise SettingsError("a gripper name is needed", field="gripper")
        if catalogue and name is not None:
            raise SettingsError("a name is for one file (a manifest names its parts)", field="name")
        given = {shown_path(a): i for i, a in enumerate(parts)}  # the order failures are listed in
        parts, empty = api.expand_inputs(list(parts))
        for exc in empty:  # a folder or pattern with no part file: its line, the batch goes on
            err(one_line(exc))
        plan = IngestPlan(gripper=gripper or "", backend=backend, units=units, force=force, jobs=jobs,
                          name=name, replace=replace,
                          chord_tol=chord_tol, merge=merge, density=density, material=material,
                          run=RunSettings(distance=distance, rotations=rotations,
                                          store_min_overlap=store_min_overlap, contact_tol=contact_tol))
        reports, failed = {}, []
        bar = Progress(enabled=not obj.quiet and sys.stderr.isatty())
        # several parts with jobs > 1: whole parts over the processes, each then on one;
        # otherwise parts in turn, each one's face pairs over the processes (the plan is
        # validated and its gripper and backend resolved before any part is read)
        if catalogue:
            items = ([] if manifest is None else api.read_manifest(manifest)) + [
                api.CatalogueItem(p) for p in parts]
            if any(it.gripper is None for it in items) and gripper is None:
                raise SettingsError("a gripper name is needed (a manifest row names none)", field="gripper")
            mapper = None
            if executor == "dask" or scheduler is not None:
                from ..cluster import dask_mapper

                mapper = dask_mapper(scheduler, workers=jobs)
            parts = [it.path for it in items]
            outcomes = ((k, it.path, got) for k, it, got in api.ingest_catalogue(
                obj.store, items, plan, mapper=mapper, progress=bar.for_parts(len(items))))
        else:
            outcomes = api.ingest_many(
                obj.store, list(parts), plan=plan,
                progress=bar.for_parts(len(parts)) if len(parts) > 1 and jobs > 1 else None,
                pair_progress=lambda k, path: bar.for_part(path, k, len(parts)))
        for k, path, got in outcomes:
            if isinstance(got, GripdbError):
                bar.done()
                if got.path is None:
                    got.path = shown_path(path)
                if obj.debug or got.exit_code not in (EXIT_INPUT, EXIT_CONFLICT):
                    outcomes.close()
                    raise got  # a database or settings problem stops the batch (the group prints it)
                err(one_line(got))
                failed.append((k, path, got.exit_code))
                continue
            if got.warnings and not obj.quiet:
                bar.done()
                for w in got.warnings:
                    note(f"warning: {shown_path(path)}: {w}")
            if got.replaced_version and not obj.quiet:
                bar.done()
                note(f"note: part {got.name!r} is now {got.part_hash[:12]} "
                     f"(was {got.replaced_version[:12]}; its runs stay, reached by that hash)")
            reports[k] = got
        bar.done()
        reports = [reports[k] for k in sorted(reports)]
        codes = {c for _, _, c in sorted(failed)} | ({EXIT_INPUT} if empty else set())
        failed = sorted([exc.path for exc in empty] + [shown_path(p) for _, p, _ in sorted(failed)],
                        key=lambda p: given.get(p, len(given)))  # in the order given, whatever ended first
        rows = [
            {"part": r.name, "part_hash": r.part_hash, "run": r.run_id, "faces": r.faces, "surfaces": r.surfaces, "pairs": r.pairs,
             "potential": r.potential, "suitable": r.suitable, "stored": r.stored,
             "reachable": r.reachable, "contact_tol": r.contact_tol,
             "seconds": round(r.seconds, 3), "status": r.status,
             "reused": (f"faces, pairs (saved {r.saved_seconds:.2f} s)" if r.reused_analysis else "-"),
             **({"chord_tol": r.chord_tol} if r.chord_tol is not None else {})}
            for r in reports
        ]
        table = [{**row, "contact tol": tol_text(row["contact_tol"])} for row in rows]
        if rows or fmt == "json":  # a table with no rows says nothing: the errors said it
            emit(fmt, {"parts": rows, "failed": failed}, table,
                 ["part", "run", "faces", "surfaces", "pairs", "potential", "suitable", "stored",
                  *(["reachable"] if any(r.reachable is not None for r in reports) else []),
                  "contact tol", "seconds", "status", "reused",
                  *(["chord_tol"] if any(r.chord_tol is not None for r in reports) else [])])
        if fmt != "json":
            if failed and len(parts) + len(empty) > 1:
                note(f"{len(failed)} of {len(parts) + len(empty)} parts failed: " + ", ".join(failed))
        if failed:
            # 6 when every failure was a refused name, else 3 (a part could not be read)
            sys.exit(EXIT_CONFLICT if codes == {EXIT_CONFLICT} else EXIT_INPUT)

    @cli.command()
    @click.option("--part", "-p", default=None, help="Part name (file name without extension).")
    @click.option("--gripper", "-g", default=None, help="Gripper name.")
    @click.option("--min-overlap", type=float, default=100.0, show_default=True,
                  help="Overlap on both faces, percent of the jaw.")
    @click.option("--spacing", type=float, default=None, callback=positive_length, help="Minimum distance between grasp centres of one pair (mm).")
    @click.option("--rotations-per-point", type=int, default=None, callback=positive_count, help="At most N grasps at one centre.")
    @click.option("--max-points", type=int, default=None, callback=positive_count, help="At most N grasps per face pair.")
    @click.option("--order", type=click.Choice(["best", "pair", "width", "security"]), default="best",
                  show_default=True,
                  help="Sort the kept grasps: best overlap first, by face pair and position, narrowest "
                       "first, or most secure first (ties: twist margin, then overlap).")
    @click.option("--limit", type=int, default=None, callback=positive_count, help="At most N grasps in all.")
    @security_options
    @run_options
    @click.option("--units", type=click.Choice(["mm", "m"]), default="mm", show_default=True,
                  help="Units of positions, contacts and widths in the output.")
    @click.option("--include-colliding", is_flag=True,
                  help="For a gripper with a body: also the grasps where the body meets the part.")
    @click.option("--resting-pose", type=int, default=None, metavar="K",
                  help="Only grasps whose gripper stays above the table with the part in resting pose K (see 'gripdb poses').")
    @click.option("--approach-cone", type=float, default=None, metavar="DEG",
                  help="With --resting-pose: only grasps approaching within DEG of straight down.")
    @format_option("table", "json", "jsonl", "csv")
    @click.option("--jobs", "-j", type=click.IntRange(1, 2), default=None,
                  help="Processes that make a large JSON or JSONL answer: 1, or 2 (this one reads "
                       "the database, both lay out records) [default: 2 when this process may use "
                       "more than one CPU].")
    @click.pass_obj
    def query(obj: Context, part, gripper, min_overlap, spacing, rotations_per_point, max_points, order,
              limit, min_security, accel, grip_force, friction, run, distance, rotations, units,
              include_colliding, resting_pose, approach_cone, fmt, jobs):
        """Grasps from the database, best first (no geometry is recomputed).

        By default the newest run of each part's current version answers; --run or
        --distance/--rotations choose another ('gripdb runs' lists them).  PART may also be
        a content hash (prefix), which reaches a replaced version."""
        from ..quick import answer as quick_answer

        options = dict(
            part=part, gripper=gripper, min_overlap=min_overlap, limit=limit,
            filters={"spacing": spacing, "rotations-per-point": rotations_per_point,
                     "max-points": max_points},
            order=order, include_colliding=include_colliding, resting_pose=resting_pose,
            approach_cone=approach_cone, run=run, distance=distance, rotations=rotations, units=units,
            min_security=min_security, accel=accel, grip_force=grip_force, friction=friction,
        )
        # a small answer from a SQLite file comes without SQLAlchemy or numpy (gripdb.quick);
        # any other from gripdb.answers: the same records
        grasps = quick_answer(obj.db_url, **options)
        if grasps is not None:
            if fmt == "table":
                click.echo(render_table(grasps, GRASP_TABLE))
            else:
                write_grasps(fmt, grasps, binary_stdout(), binary=True)
            count = len(grasps)
        elif fmt == "table":
            from ..answers import query

            grasps = query(obj.reader, **options)
            click.echo(render_table(grasps, GRASP_TABLE))
            count = len(grasps)
        else:
            from ..answers import iter_query

            # json, jsonl and csv are written as the records come, a chunk at a time
            with iter_query(obj.reader, **options) as grasps:
                count = write_grasps(fmt, grasps, binary_stdout(), binary=True,
                                     beside=jobs is None or jobs > 1)
        if not obj.quiet and fmt != "json":
            note(answered_by(grasps, count))

    @cli.command()
    @format_option("table", "json", "csv")
    def materials(fmt):
        """The materials --material names, with their densities (g/cm³): typical handbook
        values; the default (steel) is the heaviest common one, so security errs low."""
        from ..security import DEFAULT_MATERIAL, MATERIALS

        rows = [{"material": k, "density": d, "what": w + (" (default)" if k == DEFAULT_MATERIAL else "")}
                for k, (d, w) in sorted(MATERIALS.items()) if k != "aluminum"]
        emit(fmt, {"materials": rows, "default": DEFAULT_MATERIAL}, rows, ["material", "density", "what"])

    @cli.command()
    @click.argument("part")
    @format_option("table", "json")
    @click.pass_obj
    def poses(obj: Context, part, fmt):
        """The resting poses of a stored PART on a table (z = 0, up +z), most probable
        first: each one's probability and the 4 x 4 transform from the part's frame to the
        table's."""
        from .. import api

        rows = api.poses(obj.reader, part)
        table = [{"index": p["index"], "probability": round(p["probability"], 4),
                  "down (part frame)": " ".join(f"{v:.3g}" for v in p["down"])} for p in rows]
        emit(fmt, {"part": part, "poses": [{k: p[k] for k in ("index", "probability", "transform")}
                                           for p in rows]},
             table, ["index", "probability", "down (part frame)"])

    @cli.command()
    @format_option("table", "json")
    @click.pass_obj
    def grippers(obj: Context, fmt):
        """The grippers gripdb knows: built-in, from plugins, and added to the database."""
        print_grippers(obj, fmt)

    @cli.command()
    @click.pass_obj
    def migrate(obj: Context):
        """Create the database or bring its schema to this gripdb's (reading commands never
        change the database; every writing command migrates too)."""
        obj.store  # noqa: B018 - opening for writing migrates
        if not obj.quiet:
            click.echo("database schema is up to date", err=True)

    @cli.command()
    @format_option("table", "json")
    def plugins(fmt):
        """The stages in use and the plugins that provide them."""
        from .. import api

        rows = api.list_stages()
        emit(fmt, {"stages": rows}, rows, ["kind", "name", "plugin", "available", "description"])

    from .bench import add_commands as add_bench_commands
    from .gripper import add_commands as add_gripper_commands
    from .store import add_commands as add_store_commands
    from .viz import add_commands

    add_commands(cli)
    add_bench_commands(cli)
    add_store_commands(cli)
    add_gripper_commands(cli)
    return cli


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
        err(one_line(exc))
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        sys.exit(130)
    except Exception as exc:  # an unexpected failure: still one line unless --debug
        if debug:
            raise
        text = " ".join(str(exc).split())[:300]
        err(f"internal error: {type(exc).__name__}: {text} (run with --debug for the traceback)")
        sys.exit(EXIT_INTERNAL)
