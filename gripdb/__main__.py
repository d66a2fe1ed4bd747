"""``python -m gripdb``.  Python puts the current folder first on the import path for
``-m``; it is dropped before anything else loads, so a module or ``*.dist-info`` lying in the
working folder is never imported or taken for a plugin."""

import os
import sys


def _drop_working_folder() -> None:
    here = os.path.realpath(os.getcwd())
    if sys.path and (sys.path[0] in ("", ".") or os.path.realpath(sys.path[0]) == here):
        del sys.path[0]


_drop_working_folder()

from gripdb.cli import main  # noqa: E402 - after the import path is cleaned

main()
