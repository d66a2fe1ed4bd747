"""Writing the files gripdb makes: whole or not at all, and never through a link.

:func:`write_atomic` writes to a fresh temporary file beside the target (``mkstemp``
creates it with ``O_EXCL``, so a planted name or link is never opened) and renames it over
the target: ``rename`` replaces a symlink standing at the target itself, it does not follow
it.  A failure leaves the target as it was and removes the temporary file.  Python's
standard library has no atomic-write helper, hence these few lines.
"""

from __future__ import annotations

import os
import tempfile

from .errors import InputError


def write_atomic(path: str | os.PathLike, data: bytes | str) -> None:
    """Write ``data`` to ``path`` atomically (``str`` is written as UTF-8).

    Raises :class:`~gripdb.errors.InputError` with one line when the folder is missing, is
    not writable, the target is a folder, or the disk is full.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise InputError(f"the folder {folder} does not exist", path=path)
    if os.path.isdir(path) and not os.path.islink(path):
        raise InputError("is a folder, not a file", path=path)
    blob = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.", suffix=".tmp")
    except OSError as exc:
        raise InputError(f"cannot write here: {exc.strerror or exc}", path=path) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(blob)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise InputError(f"cannot write: {exc.strerror or exc}", path=path) from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
