"""Commands that draw grasps (``gripdb plot``, ``gripdb export-scene``): added to the CLI
group by :func:`add_commands`."""

from __future__ import annotations

import click


def add_commands(cli: click.Group) -> None:
    """Add the drawing commands to ``cli`` (none yet)."""
