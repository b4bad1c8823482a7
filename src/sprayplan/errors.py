"""Error types. Every error sprayplan raises on purpose derives from SprayplanError.

Errors name input options by their plain names (``Option("dose")``, the ``MissionOptions``
field or a command's own); each adapter renders them in its own words: the command line
as flags (``--dose``), the web API as they are (``dose``).
"""

from __future__ import annotations

import re
from collections.abc import Callable

Namer = Callable[[str], str]
"""How an adapter names an option: ``"dose" -> "--dose"`` on the command line."""

_MENTION = re.compile("\x1e([A-Za-z0-9_.]+)\x1f")


class Option(str):
    """The name of an input option, as opposed to a field of an input file:
    ``InputError(..., field=Option("dose"))`` is about the dose option, ``field="dose"``
    about a file's dose column."""

    __slots__ = ()


def mention(name: str) -> str:
    """The option ``name`` as a message mentions it (``f"give {mention('base')}"``):
    rendered ``'base'`` by default, in each adapter's own words by ``describe``."""
    return f"\x1e{name}\x1f"


def _quoted(name: str) -> str:
    return f"'{name}'"


def render(text: str, name: Namer | None = None) -> str:
    """``text`` with its mentioned options named by ``name`` (default: quoted)."""
    namer = name or _quoted
    return _MENTION.sub(lambda m: namer(m.group(1)), text)


class SprayplanError(Exception):
    """Base class: the CLI prints these as one line and exits non-zero."""

    field: str | None = None

    def describe(self, name: Namer | None = None) -> str:
        """The one-line message, options named by ``name`` (an adapter's words)."""
        return render(super().__str__(), name)

    def __str__(self) -> str:
        return self.describe()


class InputError(SprayplanError, ValueError):
    """Bad input data, located by file, row and field where known (``field`` an
    :class:`Option` when it is an input option rather than a file's field)."""

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        row: int | None = None,
        field: str | None = None,
    ) -> None:
        self.file = file
        self.row = row
        self.field = field
        self.message = message
        super().__init__(self.describe())

    def describe(self, name: Namer | None = None) -> str:
        where = []
        if self.file is not None:
            where.append(str(self.file))
        if self.row is not None:
            where.append(f"row {self.row}")
        if self.field is not None:
            shown = name(self.field) if name and isinstance(self.field, Option) else self.field
            where.append(f"field '{shown}'")
        text = render(self.message, name)
        return f"{', '.join(where)}: {text}" if where else text

    def __str__(self) -> str:
        return self.describe()

    def located(self, file: str | None = None, row: int | None = None) -> InputError:
        """The same error with a file (and row) filled in when it had none."""
        return InputError(
            self.message,
            file=self.file if self.file is not None else file,
            row=self.row if self.row is not None else row,
            field=self.field,
        )


class InfeasibleError(SprayplanError):
    """The mission cannot be flown as specified (for example a tree out of battery range).
    ``field`` names the option whose limit bites (``tank``, ``endurance``), when one does."""

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


class PlanValidationError(SprayplanError):
    """A plan breaks one or more rules; ``violations`` lists every one of them."""

    def __init__(self, violations: list[str]) -> None:
        self.violations = list(violations)
        head = f"plan is invalid ({len(self.violations)} violation(s)):"
        super().__init__("\n  - ".join([head, *self.violations]))
