"""The base of the library's string-valued options (integrators, velocity sources, cone kinds).

Options are enums, so a typo cannot pass silently; the command line and JSON files still use
their string values, which :meth:`Option.parse` reads with an error that lists the choices.
"""

from __future__ import annotations

import enum
from typing import TypeVar

from vffasa.errors import VFFASAError

__all__ = ["Option", "OptionError"]

_O = TypeVar("_O", bound="Option")


class OptionError(VFFASAError, ValueError):
    """A string that names none of an option's values."""


class Option(str, enum.Enum):
    """A string-valued enum: ``Option("value")`` and ``Option.parse("value")`` give the member."""

    def __str__(self) -> str:
        return str(self.value)

    @classmethod
    def parse(cls: type[_O], value: _O | str) -> _O:
        """The member for ``value`` (a member or its string value).

        Raises:
            OptionError: ``value`` is none of the members' values.
        """
        if isinstance(value, cls):
            return value
        try:
            return cls(value)
        except ValueError:
            choices = ", ".join(repr(m.value) for m in cls)
            what = (cls.__doc__ or cls.__name__).split(":")[0].strip().lower()
            raise OptionError(f"unknown {what} {value!r}; expected one of {choices}") from None

    @classmethod
    def values(cls) -> list[str]:
        """The string values, for ``argparse`` choices."""
        return [m.value for m in cls]
