"""Commands that draw grasps (``gripdb plot``, ``gripdb export-scene``): added to the CLI
group by :func:`add_commands`.  Both read the database only."""

from __future__ import annotations

import click

from .output import note, run_options


def add_commands(cli: click.Group) -> None:
    """Add the drawing commands to ``cli``."""

    @cli.command()
    @click.argument("part")
    @click.option("--gripper", "-g", required=True, help="Gripper name (see 'gripdb grippers').")
    @click.option("--pair", type=int, default=None,
                  help="Face pair to draw [default: the pair with the most grasps at the threshold; "
                       "for a gripper with a body, the most collision-free ones].")
    @click.option("--all-pairs", is_flag=True, help="One panel per pair with grasps at the threshold.")
    @click.option("--min-overlap", type=float, default=100.0, show_default=True,
                  help="Overlap on both faces, percent of the jaw.")
    @click.option("--max-footprints", type=int, default=12, show_default=True,
                  help="At most K jaw footprints per pair: spread-out grasps, centres at least the jaw's width apart.")
    @click.option("--dpi", type=int, default=130, show_default=True, help="Resolution of raster output.")
    @click.option("--output", "-o", required=True, metavar="FILE",
                  help="Picture file: .png, .svg or .pdf.")
    @click.option("--security", is_flag=True,
                  help="Colour the grasp centres by grasp security (red < 1 <= green), mark the centre of mass.")
    @click.option("--accel", type=float, default=2.0, show_default=True, metavar="G",
                  help="With --security: the part's weight times this.")
    @run_options
    @click.pass_obj
    def plot(obj, part, gripper, pair, all_pairs, min_overlap, max_footprints, dpi, output, security, accel,
             run, distance, rotations):
        """Draw PART's stored grasps for one gripper, face pair by face pair (like the
        paper's Fig. 6): faces, grasp centres, jaw footprints, jaw-face intersections (red).

        For a gripper with a body, centres are marked by whether the body meets the part:
        green dots (every angle collision-free), green rings (some angles), grey crosses
        (none); footprints are drawn for collision-free grasps only.  With --security the
        centres are coloured by the best security of their grasps instead, and a star marks
        the part's centre of mass seen in face A."""
        from .. import api
        from ..errors import SettingsError

        if pair is not None and all_pairs:
            raise SettingsError("--pair and --all-pairs exclude each other")
        _check_ext(output, ("png", "svg", "pdf"))
        if dpi <= 0:
            raise SettingsError(f"the resolution must be > 0 dpi, got {dpi}", field="dpi")
        data = api.plot(obj.reader, part, gripper, output, pair=pair, all_pairs=all_pairs,
                           min_overlap=min_overlap, max_footprints=max_footprints, dpi=dpi,
                           select={"run": run, "distance": distance, "rotations": rotations},
                           security=security, accel=accel)
        if not obj.quiet:
            pairs = ", ".join(str(p.pair) for p in data.panels)
            n = sum(p.count for p in data.panels)
            what = (f"{sum(p.reachable for p in data.panels)} reachable of {n} grasps" if data.bodied
                    else f"{n} grasps")
            note(f"wrote {output}: pair{'s' if len(data.panels) > 1 else ''} {pairs}, {what} "
                 f"(run {data.run_id}, part {data.part_hash[:12]})")

    @cli.command("export-scene")
    @click.argument("part")
    @click.option("--gripper", "-g", required=True, help="Gripper name (see 'gripdb grippers').")
    @click.option("--top", type=int, default=20, show_default=True, help="Best N grasps to show.")
    @click.option("--min-overlap", type=float, default=100.0, show_default=True,
                  help="Overlap on both faces, percent of the jaw.")
    @click.option("--body", is_flag=True,
                  help="Also draw the gripper's body at each grasp (each finger's sweep from "
                       "pre-grasp to contact, and the palm; semi-transparent, one mesh "
                       "grasp_<k>_body per grasp).  Needs a gripper with a body.")
    @click.option("--include-colliding", is_flag=True,
                  help="For a gripper with a body: show the best grasps whether or not the body "
                       "meets the part [default: collision-free grasps only].")
    @click.option("--output", "-o", required=True, metavar="FILE",
                  help="Scene file: .glb (binary glTF) or .html (self-contained three.js viewer).")
    @run_options
    @click.pass_obj
    def export_scene_cmd(obj, part, gripper, top, min_overlap, body, include_colliding, output, run, distance,
                         rotations):
        """Write PART's mesh with its best grasps' contact polygons as thin plates on both
        faces, and with --body the gripper's fingers and palm at each; in metres, as glTF
        means."""
        from .. import api

        _check_ext(output, ("glb", "html"))
        grasps = api.export_scene(obj.reader, part, gripper, output, top=top, min_overlap=min_overlap,
                                  body=body, include_colliding=include_colliding,
                                  select={"run": run, "distance": distance, "rotations": rotations})
        if not obj.quiet:
            extra = f", {len(grasps)} bodies" if body else ""
            note(f"wrote {output}: {part} with {len(grasps)} grasps ({2 * len(grasps)} plates{extra})")


def _check_ext(path: str, allowed: tuple[str, ...]) -> None:
    """The output's kind, and that it may be written (a link or FIFO refused before the work)."""
    from ..errors import SettingsError
    from ..files import check_output

    ext = path.rsplit(".", 1)[-1].lower() if "." in path else ""
    if ext not in allowed:
        raise SettingsError(f"cannot write {path!r}: use " + ", ".join("." + a for a in allowed))
    check_output(path)
