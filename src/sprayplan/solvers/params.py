"""A method's knobs from a TOML file: ``Params.from_file(path)`` (``sprayplan plan --params``).

The file holds the knobs of one method at its top level, with the names and types of that
method's frozen ``Params`` dataclass (a float knob takes an integer too; a pair takes an array
of two); knobs it leaves out keep their defaults::

    # memetic.toml
    population = 30
    ils_ruin = [10, 30]
"""

from __future__ import annotations

import dataclasses
import os
import sys
import types
import typing
from typing import Any, TypeVar

from ..errors import InputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

P = TypeVar("P", bound="FromFile")


class FromFile:
    """Gives a method's frozen ``Params`` dataclass the constructor :meth:`from_file`."""

    @classmethod
    def from_file(cls: type[P], path: str | os.PathLike[str]) -> P:
        """The params a TOML file gives, over the defaults.

        Parameters
        ----------
        path : path
            A TOML file of ``knob = value`` lines.

        Returns
        -------
        Params
            The method's params, checked as the dataclass checks them.

        Raises
        ------
        InputError
            On a file that cannot be read or is not TOML, an unknown knob, a value of the
            wrong type, or one the method's checks refuse; naming the file and the knob.
        """
        file = str(path)
        try:
            with open(path, "rb") as f:
                doc = tomllib.load(f)
        except OSError as e:
            raise InputError(f"cannot read: {e.strerror or e}", file=file) from None
        except tomllib.TOMLDecodeError as e:
            raise InputError(f"not TOML: {e}", file=file) from None
        fields = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        hints = typing.get_type_hints(cls)
        values: dict[str, Any] = {}
        for key, value in doc.items():
            if key not in fields:
                known = ", ".join(sorted(fields)) or "none"
                raise InputError(f"unknown knob (this method's knobs: {known})", file=file,
                                 field=key)
            values[key] = _coerce(hints[key], value, file, key)
        try:
            return cls(**values)
        except ValueError as e:
            raise InputError(str(e), file=file) from None

    def to_dict(self) -> dict[str, Any]:
        """Every knob by name (as ``plan.json`` records them)."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]


def _coerce(hint: Any, value: Any, file: str, key: str) -> Any:
    """``value`` as the type ``hint`` names (None is never a TOML value: leave the knob out)."""
    options = typing.get_args(hint) if isinstance(hint, types.UnionType) else (hint,)
    for t in options:
        if t is type(None):
            continue
        if t is bool and isinstance(value, bool):
            return value
        if t is int and isinstance(value, int) and not isinstance(value, bool):
            return value
        if t is float and isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        if t is str and isinstance(value, str):
            return value
        if typing.get_origin(t) is tuple and isinstance(value, list):
            kinds = typing.get_args(t)
            if len(kinds) == len(value):
                return tuple(_coerce(k, v, file, key) for k, v in zip(kinds, value))
    wanted = " or ".join(_name(t) for t in options if t is not type(None))
    raise InputError(f"expected {wanted}, got {value!r}", file=file, field=key)


def _name(t: Any) -> str:
    if typing.get_origin(t) is tuple:
        return f"an array of {len(typing.get_args(t))} values"
    return {int: "an integer", float: "a number", str: "a string", bool: "true/false"}.get(
        t, str(t))
