"""Database commands: ``gripdb export`` and ``gripdb stats``."""

from __future__ import annotations

import json

import click

from .output import note


def add_commands(cli: click.Group) -> None:
    @cli.command()
    @click.option("--part", "-p", required=True, help="Part name.")
    @click.option("--gripper", "-g", required=True, help="Gripper name.")
    @click.option("--min-overlap", type=float, default=100.0, show_default=True)
    @click.option("--output", "-o", required=True, metavar="FILE",
                  help="FILE.json (the query's JSON) or FILE.csv (the query's CSV); '-' writes "
                       "the JSON to stdout (for a pipe, FIFO or device: files are written only "
                       "as regular files, never through a link).")
    @click.pass_obj
    def export(obj, part, gripper, min_overlap, output):
        """Write a part's grasps for one gripper to a file, in the query's schema."""
        from .. import api
        from ..errors import SettingsError
        from ..files import write_atomic
        from .output import grasps_csv

        ext = "json" if output == "-" else output.rsplit(".", 1)[-1].lower() if "." in output else ""
        if ext not in ("json", "csv"):
            raise SettingsError(f"cannot export to .{ext or '(none)'}", hint="use .json or .csv")
        grasps = api.query(obj.reader, part=part, gripper=gripper, min_overlap=min_overlap)
        text = (json.dumps({"count": len(grasps), "grasps": grasps}, indent=2) + "\n"
                if ext == "json" else grasps_csv(grasps))
        if output == "-":
            click.echo(text, nl=False)
            return
        write_atomic(output, text)  # never a half-written export, never through a link
        if not obj.quiet:
            note(f"wrote {len(grasps)} grasps to {output}")

    @cli.command()
    @click.option("--format", "fmt", type=click.Choice(["table", "json"]), default="table", show_default=True)
    @click.pass_obj
    def stats(obj, fmt):
        """Counts per part and gripper, and the database's size."""
        from .. import api
        from .output import echo_json, render_table

        st = api.stats(obj.reader)
        if fmt == "json":
            echo_json(st)
            return
        click.echo(render_table(st["by_part_gripper"], ["part", "gripper", "runs", "grasps"]))
        t = st["totals"]
        size = st["storage_bytes"]
        click.echo(f"\n{t['parts']} parts, {t['grippers']} grippers, {t['runs']} runs, {t['grasps']} grasps"
                   + (f"; {size / 1e6:.1f} MB" if size is not None else ""))
