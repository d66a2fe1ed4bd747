"""Database commands: ``gripdb export`` and ``gripdb stats``."""

from __future__ import annotations

import click

from .checks import positive_count
from .output import answered_by, emit, format_option, note, run_options, security_options, tol_text


def add_commands(cli: click.Group) -> None:
    @cli.command()
    @click.option("--part", "-p", required=True, help="Part name (or content hash).")
    @click.option("--gripper", "-g", required=True, help="Gripper name.")
    @click.option("--min-overlap", type=float, default=100.0, show_default=True)
    @click.option("--order", type=click.Choice(["best", "pair", "width", "security"]), default="best",
                  show_default=True, help="Sort as query does.")
    @click.option("--limit", type=int, default=None, callback=positive_count, help="The first N grasps only.")
    @security_options
    @click.option("--include-colliding", is_flag=True,
                  help="For a gripper with a body: also the grasps where the body meets the part.")
    @run_options
    @click.option("--units", type=click.Choice(["mm", "m"]), default="mm", show_default=True,
                  help="Units of positions, contacts and widths (json, csv; moveit is always m).")
    @click.option("--format", "fmt", type=click.Choice(["json", "csv", "moveit"]), default=None,
                  help="Output format [default: from the file's extension: .json, .csv, .yaml (moveit); json for -].")
    @click.option("--output", "-o", required=True, metavar="FILE",
                  help="FILE.json, FILE.csv, FILE.yaml, or - for stdout (files are written only as "
                       "regular files, never through a link).")
    @click.option("--part-frame", default=None, help="moveit: the part's frame id [default: the part name].")
    @click.option("--flange-frame", default="flange", show_default=True,
                  help="moveit: the end-effector's parent link (grasp_pose is its pose).")
    @click.option("--joint", "joints", multiple=True,
                  help="moveit: a finger joint name (repeat) [default: <gripper>_finger_a_joint, _b_joint].")
    @click.option("--joint-scale", type=float, default=0.5, show_default=True,
                  help="moveit: joint position = scale x opening (m) + offset.")
    @click.option("--joint-offset", type=float, default=0.0, show_default=True)
    @click.option("--approach", type=click.FloatRange(min=0), default=100.0, show_default=True,
                  help="moveit: pre-grasp approach distance (mm); the minimum is half of it.")
    @click.option("--retreat", type=click.FloatRange(min=0), default=100.0, show_default=True,
                  help="moveit: post-grasp retreat distance (mm); the minimum is half of it.")
    @click.pass_obj
    def export(obj, part, gripper, min_overlap, order, limit, min_security, accel, grip_force, friction,
               include_colliding, run, distance, rotations, units, fmt,
               output, part_frame, flange_frame, joints, joint_scale, joint_offset, approach, retreat):
        """Write a part's grasps for one gripper to a file: the query's JSON or CSV, or
        MoveIt grasps (a YAML list of ROS 2 moveit_msgs/msg/Grasp, metres)."""
        from .. import api
        from ..errors import SettingsError
        from ..files import check_output, write_atomic

        if output != "-":
            check_output(output)  # a planted link or FIFO refused before the query
        if fmt is None and output == "-":
            fmt = "json"  # stdout: the query's JSON unless --format says otherwise
        if fmt is None:
            ext = output.rsplit(".", 1)[-1].lower() if "." in output else ""
            fmt = {"json": "json", "csv": "csv", "yaml": "moveit", "yml": "moveit"}.get(ext)
            if fmt is None:
                raise SettingsError(f"cannot tell the format of {output!r}",
                                    hint="use .json, .csv or .yaml, or give --format")
        mo = api.MoveItOptions(part_frame=part_frame, flange_frame=flange_frame, joints=tuple(joints) or None,
                               joint_scale=joint_scale, joint_offset=joint_offset, approach=approach,
                               retreat=retreat)
        text, grasps = api.export_grasps(
            obj.reader, part, gripper, fmt, min_overlap=min_overlap, units=units, limit=limit, order=order,
            include_colliding=include_colliding, min_security=min_security, accel=accel,
            grip_force=grip_force, friction=friction,
            select={"run": run, "distance": distance, "rotations": rotations}, moveit=mo)
        if output == "-":
            click.echo(text, nl=False)
        else:
            write_atomic(output, text)  # never a half-written export, never through a link
        if not obj.quiet:
            note(f"wrote {len(grasps)} grasps to {'stdout' if output == '-' else output} "
                 f"({answered_by(grasps).split(' from ', 1)[1]})")

    @cli.group(invoke_without_command=True)
    @format_option("table", "json", "csv")
    @click.pass_context
    def parts(ctx, fmt):
        """The stored part versions, current ones first: each name points at one version
        (content hash and units); replaced versions keep their runs."""
        if ctx.invoked_subcommand is not None:
            return
        from .. import api

        rows = api.list_parts(ctx.obj.reader)
        table = [{**r, "version": "current" if r["current"] else "replaced", "runs": len(r["runs"]),
                  "grippers": ", ".join(sorted({x["gripper"] for x in r["runs"]})),
                  "names": ", ".join(r["names"])} for r in rows]
        emit(fmt, {"parts": rows}, table,
             ["name", "version", "content_hash", "units", "triangles", "runs", "grippers"])

    @parts.command("rm")
    @click.argument("part")
    @click.option("--cascade", is_flag=True, help="Also delete the part's runs and their grasps.")
    @click.pass_obj
    def parts_rm(obj, part, cascade):
        """Delete PART: a name (every version stored under it) or a content hash (that
        version), with its faces and analyses; its runs and grasps only with --cascade."""
        from .. import api

        done = api.remove_part(obj.store, part, cascade=cascade)
        if not obj.quiet:
            n = len(done["versions"])
            note(f"deleted part {part!r}: {n} version{'s' if n != 1 else ''}, {done['runs']} runs, "
                 f"{done['grasps']} grasps")

    @cli.command()
    @click.option("--part", "-p", default=None, help="Only the runs of this part (name: every version; or a hash).")
    @format_option("table", "json", "csv")
    @click.pass_obj
    def runs(obj, part, fmt):
        """The stored runs: id, part version, gripper, settings and counts; 'answers' marks
        the run a query uses by default for its part and gripper."""
        from .. import api

        rows = api.list_runs(obj.reader, part)
        table = [{**r, "part_hash": r["part_hash"][:12],
                  "distance": r["settings"].get("distance"), "rotations": r["settings"].get("rotations"),
                  "floor": r["settings"].get("store_min_overlap"),
                  "contact tol": tol_text(r["contact_tol"]),
                  "answers": "yes" if r["answers"] else "-"} for r in rows]
        emit(fmt, {"runs": rows}, table,
             ["run", "part", "part_hash", "part_units", "gripper", "distance", "rotations", "floor",
              "contact tol", "backend", "potential", "suitable", "stored", "created_at", "answers"])

    @cli.command()
    @format_option("table", "json", "csv")
    @click.pass_obj
    def stats(obj, fmt):
        """Counts per part and gripper, and the database's size."""
        from .. import api
        from .output import render_table

        st = api.stats(obj.reader)
        if fmt != "table":
            emit(fmt, st, st["by_part_gripper"], ["part", "gripper", "run", "grasps", "runs"])
            return
        click.echo(render_table(st["by_part_gripper"], ["part", "gripper", "run", "grasps", "runs"]))
        t = st["totals"]
        size = st["storage_bytes"]
        click.echo(f"\n{t['parts']} parts, {t['grippers']} grippers, {t['runs']} runs, {t['grasps']} grasps"
                   + (f"; {size / 1e6:.1f} MB" if size is not None else ""))
