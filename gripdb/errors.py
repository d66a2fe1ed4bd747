"""gripdb's own error type and the exit codes the CLI maps it to (README: "Exit codes")."""

from __future__ import annotations

#: exit codes, documented in the README
EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USAGE = 2
EXIT_INPUT = 3
EXIT_NOT_FOUND = 4
EXIT_STORE = 5
EXIT_CONFLICT = 6


class GripdbError(Exception):
    """An error gripdb expected: the CLI prints it as one line and exits non-zero."""

    exit_code = EXIT_INTERNAL

    def __init__(self, message: str, *, hint: str | None = None, path: str | None = None,
                 field: str | None = None):
        super().__init__(message)
        self.message = message
        self.hint = hint
        self.path = path
        #: the setting the error is about (``distance``, ``units``, ...), for a caller that
        #: names settings its own way (the CLI says ``--distance``)
        self.field = field

    def one_line(self) -> str:
        text = f"{self.path}: {self.message}" if self.path else self.message
        if self.hint:
            text += f" ({self.hint})"
        from .tables import printable

        return printable(text)


class InputError(GripdbError):
    """A mesh or settings file that cannot be used."""

    exit_code = EXIT_INPUT


class SettingsError(GripdbError):
    """Settings out of range."""

    exit_code = EXIT_USAGE


class NotFoundError(GripdbError):
    """An unknown gripper, backend, part or other named thing."""

    exit_code = EXIT_NOT_FOUND


class StoreError(GripdbError):
    """The database cannot be opened, read or written."""

    exit_code = EXIT_STORE


class ConflictError(GripdbError):
    """A request that would change what a name means: a different part under a stored name."""

    exit_code = EXIT_CONFLICT
class WorkerLost(GripdbError):
    """A worker process died (killed, out of memory) while computing one item, and again
    when it was retried: that item (a part of a batch) failed, the others go on.  The exit
    code is the one of a batch where some parts failed."""

    exit_code = EXIT_INPUT
