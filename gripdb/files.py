"""Writing the files gripdb makes: whole or not at all, and never through a link.

:func:`write_atomic` writes to a fresh temporary file beside the target, opened with
``O_CREAT | O_EXCL | O_NOFOLLOW`` and mode 0600 (a planted name or link is never opened,
and nobody else reads a half-written file), fsyncs it, gives it the umask's mode, renames
it over the target and fsyncs the folder, so the new name survives a crash.  The target
must be missing or a regular file: a symbolic link (to a file, or dangling), a FIFO, a
device or a folder at the target is refused with one line (name the file itself, or, for
``gripdb export``, write to stdout with ``-o -``).  Every failure (disk full, read-only
folder, no permission) removes the temporary file and raises one line.  Python's standard
library has no atomic-write helper and the packages that have one (``atomicwrites``, no
longer maintained) neither refuse links nor fsync the folder, hence these lines.
"""

from __future__ import annotations

import errno
import os
import secrets
import stat

from .errors import InputError

_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def check_target(path: str) -> None:
    """Refuse ``path`` unless it is missing or a regular file (never a link)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise InputError(f"cannot write: {exc.strerror or exc}", path=path) from None
    if stat.S_ISLNK(st.st_mode):
        raise InputError("is a symbolic link; gripdb does not write through links",
                         path=path, hint="remove the link, or name the file it points to")
    for test, what in _KINDS:
        if test(st.st_mode):
            raise InputError(f"is {what}, not a regular file; gripdb writes only regular files",
                             path=path)


def check_output(path: str | os.PathLike) -> str:
    """The checks :func:`write_atomic` makes before it writes (the folder exists, the
    target is missing or a regular file), to be made before the work whose result it will
    write, so a planted link is refused at once; the folder."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise InputError(f"the folder {folder} does not exist", path=path)
    check_target(path)
    return folder


def write_atomic(path: str | os.PathLike, data: bytes | str) -> None:
    """Write ``data`` to ``path`` atomically (``str`` is written as UTF-8).

    Raises :class:`~gripdb.errors.InputError` with one line when the folder is missing or
    not writable, the target is a link or not a regular file, or the disk is full; the
    target is then as it was and no temporary file is left.
    """
    path = os.fspath(path)
    folder = check_output(path)
    blob = data.encode("utf-8") if isinstance(data, str) else bytes(data)
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    fd = tmp = None
    try:
        for _ in range(100):
            tmp = os.path.join(folder, f".{os.path.basename(path)}.{secrets.token_hex(6)}.tmp")
            try:
                fd = os.open(tmp, flags, 0o600)
                break
            except FileExistsError:
                continue
        else:
            raise OSError(errno.EEXIST, "no free temporary name")
        view = memoryview(blob)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
        os.fchmod(fd, 0o666 & ~_umask())
        os.close(fd)
        fd = None
        os.replace(tmp, path)  # replaces a name, never follows it
        tmp = None
        _fsync_folder(folder)
    except OSError as exc:
        raise InputError(_reason(exc, folder), path=path) from None
    finally:
        if fd is not None:
            os.close(fd)
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def _reason(exc: OSError, folder: str) -> str:
    if exc.errno == errno.ENOSPC:
        return "cannot write: the disk is full"
    if exc.errno == errno.EROFS:
        return f"cannot write: {folder} is on a read-only file system"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return f"cannot write: no permission to write in {folder}"
    return f"cannot write: {exc.strerror or exc}"


def _fsync_folder(folder: str) -> None:
    try:
        dfd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return  # a folder we may rename in but not open (rare): the file itself is synced
    try:
        os.fsync(dfd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.EBADF):  # folders that cannot be synced
            raise
    finally:
        os.close(dfd)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
