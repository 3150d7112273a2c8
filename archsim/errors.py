"""User-facing errors: one line naming the argument or key, the value and what is allowed.

The CLI turns a :class:`ConfigError` into that line on stderr and exit code 2,
with no traceback and nothing written.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """Bad input: an argument, a key of a config file, or a value out of range.

    Parameters
    ----------
    key : str
        The argument (``--lag``) or the dotted key (``pipeline.stage2.processors``).
    value : object
        The offending value, as given.
    allowed : str
        What would have been accepted, in words (``"an integer >= 0"``).
    where : str, optional
        The file the key came from, if any.
    """

    def __init__(self, key: str, value: object, allowed: str, where: str | None = None):
        self.key = key
        self.value = value
        self.allowed = allowed
        self.where = where
        prefix = f"{where}: " if where else ""
        super().__init__(f"{prefix}{key} = {value!r}: expected {allowed}")


def check_keys(table: dict, allowed: set[str] | frozenset[str], scope: str, where: str | None = None) -> None:
    """Reject unknown keys in a config table (a misspelt key never silently means 'default')."""
    for key in table:
        if key not in allowed:
            name = f"{scope}.{key}" if scope else key
            raise ConfigError(name, table[key], "one of the known keys: " + ", ".join(sorted(allowed)), where)
