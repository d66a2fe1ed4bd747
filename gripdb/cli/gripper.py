"""``gripdb gripper add|show|list|remove``: grippers kept in the database, added to the CLI
group by :func:`add_commands`.

A user gripper is a row of the ``grippers`` table with source ``user``; ``--gripper NAME``
finds it after the built-in and plugin grippers (:func:`gripdb.store.grippers.resolve`).
"""

from __future__ import annotations

import click

from .output import note


def add_commands(cli: click.Group) -> None:
    """Add the ``gripper`` command group to ``cli``."""
    from .output import echo_json, format_option

    @cli.group()
    def gripper():
        """Add, show, list and remove grippers kept in the database."""

    @gripper.command("add")
    @click.argument("name")
    @click.option("--rect", metavar="WxH", default=None, help="Rectangular jaw W x H mm, centred on the origin.")
    @click.option("--polygon", metavar='"u,v u,v ..."', default=None,
                  help="Jaw polygon in the (u, v) frame (u across the finger, v palm to fingertip), mm.")
    @click.option("--polygon-b", metavar='"u,v u,v ..."', default=None,
                  help="Finger B's polygon when it differs, in the same (u, v) frame as finger A's "
                       "(seen looking along finger A's closing direction).")
    @click.option("--from", "from_file", type=click.Path(dir_okay=False), default=None,
                  help="A TOML gripper file (jaw_a, jaw_b, opening, description, finger_mesh).")
    @click.option("--from-mesh", type=click.Path(dir_okay=False), default=None,
                  help="A jaw pad mesh: its largest planar face (or the one facing --normal) is the jaw.")
    @click.option("--normal", metavar="x,y,z", default=None,
                  help="With --from-mesh: take the planar face whose outward normal is closest to this.")
    @click.option("--units", default="mm", show_default=True, help="Units of the --from-mesh file.")
    @click.option("--opening", metavar="MIN..MAX", default=None,
                  help="Distance between the jaws, mm [default 0..200, or the file's].")
    @click.option("--finger-mesh", type=click.Path(dir_okay=False), default=None,
                  help="Mesh of the finger body, kept for collision checks (part of the definition).")
    @click.option("--finger", metavar="TxL", default=None,
                  help="Body: each finger THICKNESS (outward of the pad) x LENGTH (back from the pad to the palm), mm.")
    @click.option("--palm", type=float, metavar="DEPTH", default=None,
                  help="Body: the palm's depth behind the fingers, mm (with --finger).")
    @click.option("--clearance", type=float, default=None,
                  help="Body: the fingers open this much wider on each side before closing, mm [default 0].")
    @click.option("--finger-width", type=float, default=None, help="Body: finger width across, mm [default: the pad's].")
    @click.option("--palm-width", type=float, default=None, help="Body: palm width across, mm [default: the pads'].")
    @click.option("--finger-mesh-a", type=click.Path(dir_okay=False), default=None,
                  help="Body: finger A as a mesh in the grasp frame at --mesh-opening (checked by its hull, conservatively).")
    @click.option("--finger-mesh-b", type=click.Path(dir_okay=False), default=None,
                  help="Body: finger B's mesh [default: finger A's, mirrored].")
    @click.option("--palm-mesh", type=click.Path(dir_okay=False), default=None, help="Body: the palm as a mesh.")
    @click.option("--mesh-opening", type=float, default=None, help="The opening at which the finger meshes are given, mm.")
    @click.option("--description", default=None, help="A line about the gripper.")
    @click.option("--grip-force", type=float, default=None, metavar="N",
                  help="Grip force per finger in N, for grasp security [default: 100].")
    @click.option("--friction", type=float, default=None, metavar="MU",
                  help="Pad friction coefficient on the part, for grasp security [default: 0.3].")
    @click.option("--replace", is_flag=True, help="Replace a user gripper of this name with a different definition.")
    @click.option("--cascade", is_flag=True,
                  help="With --replace: also delete the stored runs (and grasps) of the old definition.")
    @format_option("table", "json")
    @click.pass_obj
    def add(obj, name, rect, polygon, polygon_b, from_file, from_mesh, normal, units, opening,
            finger_mesh, finger, palm, clearance, finger_width, palm_width, finger_mesh_a,
            finger_mesh_b, palm_mesh, mesh_opening, description, grip_force, friction, replace,
            cascade, fmt):
        """Store gripper NAME in the database (source "user").

        Give the jaw as --rect, --polygon, --from (TOML) or --from-mesh.  Re-adding the same
        definition changes nothing; a name a built-in or plugin gripper has is refused."""
        import os

        from .. import grippers as G
        from ..errors import SettingsError
        from ..plugins import get_registry
        from ..store.grippers import add_user_gripper

        given = [k for k, v in (("--rect", rect), ("--polygon", polygon), ("--from", from_file),
                                ("--from-mesh", from_mesh)) if v is not None]
        if len(given) != 1:
            raise SettingsError("give the jaw with exactly one of --rect, --polygon, --from, --from-mesh"
                                + (f" (got {', '.join(given)})" if given else ""))
        if normal is not None and from_mesh is None:
            raise SettingsError("--normal goes with --from-mesh")
        if cascade and not replace:
            raise SettingsError("--cascade goes with --replace (to delete runs, use 'gripdb gripper remove --cascade')")
        G.check_name(name)
        body_opts = {"--palm": palm, "--clearance": clearance, "--finger-width": finger_width,
                     "--palm-width": palm_width, "--finger-mesh-a": finger_mesh_a,
                     "--finger-mesh-b": finger_mesh_b, "--palm-mesh": palm_mesh,
                     "--mesh-opening": mesh_opening}
        body = None
        if finger is not None:
            if palm is None:
                raise SettingsError("a body needs --palm DEPTH with --finger")
            t, length = G.parse_finger(finger)
            body = G.make_body(t, length, palm, clearance or 0.0, finger_width=finger_width,
                               palm_width=palm_width, finger_a_mesh=finger_mesh_a,
                               finger_b_mesh=finger_mesh_b, palm_mesh=palm_mesh,
                               mesh_opening=mesh_opening, mesh_units=units)
        elif any(v is not None for v in body_opts.values()):
            given = [k for k, v in body_opts.items() if v is not None]
            raise SettingsError(f"{', '.join(given)} {'describe' if len(given) > 1 else 'describes'} a body: "
                                "give --finger THICKNESSxLENGTH and --palm DEPTH too")
        reg = get_registry()
        notes: list[str] = []
        if from_file is not None:
            if polygon_b is not None:
                raise SettingsError("--polygon-b does not go with --from (put jaw_b in the file)")
            g = G.gripper_from_toml(name, from_file)
            lo, hi = (g.opening_min, g.opening_max) if opening is None else G.parse_opening(opening)
            g = G.user_gripper(name, g.jaw_a, g.jaw_b, lo, hi,
                               description=g.description if description is None else description,
                               finger_mesh=g.finger_mesh if finger_mesh is None else os.path.abspath(finger_mesh),
                               body=g.body if body is None else body,
                               grip_force=g.grip_force if grip_force is None else grip_force,
                               friction=g.friction if friction is None else friction)
        else:
            if from_mesh is not None:
                jm = G.jaw_from_mesh(from_mesh, None if normal is None else G.parse_vector(normal),
                                     units=units, registry=reg)
                jaw_a = jm.polygon
                notes = [f"{from_mesh}: jaw face with outward normal {G._vec(jm.normal)}, "
                         f"area {jm.area:.6g} mm², centre {G._vec(jm.centroid)}", *jm.notes]
            elif rect is not None:
                jaw_a = G.parse_rect(rect)
            else:
                jaw_a = G.parse_polygon(polygon)
            jaw_b = None if polygon_b is None else G.parse_polygon(polygon_b, what="--polygon-b")
            lo, hi = (0.0, 200.0) if opening is None else G.parse_opening(opening)
            g = G.user_gripper(name, jaw_a, jaw_b, lo, hi, description=description or "",
                               finger_mesh=None if finger_mesh is None else os.path.abspath(finger_mesh),
                               body=body, grip_force=grip_force, friction=friction)
        if not obj.quiet:
            for n in notes:
                note(f"note: {n}")
        status = add_user_gripper(obj.store, g, replace=replace, cascade=cascade, registry=reg)
        d = G.describe(g, "database")
        d["status"] = status
        if fmt == "json":
            echo_json(d)
        else:
            click.echo(f"{status}: gripper {name!r}, jaw area {d['jaw_a_area']:g} mm²"
                       + ("" if g.symmetric else f" / {d['jaw_b_area']:g} mm² (finger B)")
                       + f", opening {g.opening_min:g}..{g.opening_max:g} mm"
                       + f", grip {d['grip_force']:g} N, friction {d['friction']:g}"
                       + ("" if g.body is None else
                          f", body: fingers {g.body.finger_thickness:g} x {g.body.finger_length:g} mm, "
                          f"palm {g.body.palm_depth:g} mm, clearance {g.body.clearance:g} mm"))

    @gripper.command("show")
    @click.argument("name")
    @format_option("table", "json")
    @click.pass_obj
    def show(obj, name, fmt):
        """One gripper (built-in, plugin or database): polygons, opening, source, hash."""
        from ..store.grippers import show as show_gripper

        d = show_gripper(obj.reader, name)
        if fmt == "json":
            echo_json(d)
            return
        for k in ("name", "plugin", "source", "description", "opening_min", "opening_max",
                  "symmetric", "jaw_a_area", "jaw_b_area", "finger_mesh", "grip_force", "friction",
                  "definition_hash", "runs"):
            v = d[k]
            if k in d["defaults"]:
                v = f"{v:g} (default)"
            click.echo(f"{k:16} {'' if v is None else v}")
        click.echo(f"{'jaw_a':16} " + " ".join(f"{u:g},{v:g}" for u, v in d["jaw_a"]))
        if d["jaw_b"] is not None:
            click.echo(f"{'jaw_b':16} " + " ".join(f"{u:g},{v:g}" for u, v in d["jaw_b"]))
        if d["body"] is not None:
            b = d["body"]
            click.echo(f"{'body':16} fingers {b['finger_thickness']:g} x {b['finger_length']:g} mm, "
                       f"palm {b['palm_depth']:g} mm, clearance {b['clearance']:g} mm"
                       + "".join(f", {k} {b[k]:g} mm" for k in ("finger_width", "palm_width", "palm_thickness")
                                 if b.get(k) is not None)
                       + ("" if not any(b.get(k) for k in ("finger_a_mesh", "finger_b_mesh", "palm_mesh"))
                          else ", meshes"))

    @gripper.command("list")
    @format_option("table", "json")
    @click.pass_obj
    def list_cmd(obj, fmt):
        """Every gripper known: built-in, from plugins and from the database (the same as
        'gripdb grippers')."""
        from .output import print_grippers

        print_grippers(obj, fmt)

    @gripper.command("remove")
    @click.argument("name")
    @click.option("--cascade", is_flag=True, help="Also delete the stored runs that use it, and their grasps.")
    @click.pass_obj
    def remove(obj, name, cascade):
        """Delete user gripper NAME from the database.  Refused while stored runs use it,
        unless --cascade (then they go too, in one transaction)."""
        from ..store.grippers import remove_user_gripper

        r = remove_user_gripper(obj.store, name, cascade=cascade)
        if not obj.quiet:
            extra = f" and {r['runs']} runs ({r['grasps']} grasps)" if r["runs"] else ""
            note(f"removed gripper {name!r}{extra}")
