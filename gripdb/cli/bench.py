"""``gripdb bench``: the paper's Table 2 for the clipping backends, side by side."""

from __future__ import annotations

import click

from .output import format_option


def add_commands(cli: click.Group) -> None:
    @cli.command()
    @click.argument("parts", nargs=-1, type=click.Path(exists=True, dir_okay=False))
    @click.option("--backend", "backends", multiple=True,
                  help="Backends to measure (repeatable) [default: every available one].")
    @click.option("--gripper", "-g", default="jaw-20x30", show_default=True)
    @click.option("--subset", type=int, default=300, show_default=True,
                  help="Slow backends are timed on this many random placements per pair.")
    @click.option("--repeat", type=int, default=3, show_default=True,
                  help="Best of N timings per backend and part.")
    @click.option("--seed", type=int, default=0, show_default=True)
    @click.option("--ingest", "ingests", multiple=True, type=click.Path(exists=True, dir_okay=False),
                  help="Also ingest this mesh whole (repeatable), in a child process per grid "
                       "step, and report its time and peak resident memory.")
    @click.option("--ingest-distance", "distances", multiple=True, type=float,
                  help="Grid steps for --ingest (repeatable) [default: 5 and 1 mm].")
    @format_option("table", "json")
    @click.option("--json", "as_json", is_flag=True, hidden=True, help="Same as --format json (deprecated).")
    @click.pass_obj
    def bench(obj, parts, backends, gripper, subset, repeat, seed, ingests, distances, fmt, as_json):
        """Measure clipping backends on PARTS [default: the shipped samples]: potential and
        suitable positions, µs per position, and stability (share of placements whose
        overlap matches the exact reference within 1e-6 of the jaw's area)."""
        from ..bench import render, run_bench
        from .output import echo_json

        rows = run_bench(parts=list(parts) or None, backends=list(backends) or None,
                         gripper=gripper, subset=subset, repeat=repeat, seed=seed)
        whole = []
        if ingests:
            from ..bench import ingest_memory

            whole = ingest_memory(list(ingests), tuple(distances) or (5.0, 1.0), gripper)
        if as_json:
            click.echo("warning: --json is deprecated: use --format json", err=True)
            fmt = "json"
        if fmt == "json":
            from ..bench import peak_rss_mb

            echo_json({"rows": rows, "peak_rss_mb": peak_rss_mb(), "ingest": whole})
        else:
            click.echo(render(rows))
            if whole:
                from .output import render_table

                click.echo("\nwhole ingests, each in its own process (--jobs 1, empty database):\n"
                           + render_table(whole, list(whole[0])))
