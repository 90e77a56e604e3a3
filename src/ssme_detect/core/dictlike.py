"""Result objects that were dicts before 0.3 and still read as one, with a warning.

A class that mixes in :class:`DeprecatedDictAccess` and defines ``_as_dict()`` answers
``obj[key]``, ``key in obj``, ``obj.get(key)``, ``obj.keys()`` and iteration as the dict of
0.2 did, each with a :class:`DeprecationWarning` that points at the caller and names the
attribute to use instead. The access goes in 0.4.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from typing import Any

__all__ = ["DeprecatedDictAccess"]


class DeprecatedDictAccess:
    """Read-only dict access to a result object, deprecated (see the module notes)."""

    def _as_dict(self) -> dict[str, Any]:
        raise NotImplementedError

    def _warn(self, what: str) -> None:
        warnings.warn(
            f"{type(self).__name__}{what}: this result was a dict before 0.3 and is an object "
            "now (answers are objects since 0.3; reading them as dicts goes in 0.4); use its "
            "attributes or to_dict()",
            DeprecationWarning,
            stacklevel=3,
        )

    def __getitem__(self, key: str) -> Any:
        self._warn(f"[{key!r}]")
        return self._as_dict()[key]

    def __contains__(self, key: object) -> bool:
        self._warn(f": {key!r} in ...")
        return key in self._as_dict()

    def __iter__(self) -> Iterator[str]:
        self._warn(": iterating its keys")
        return iter(self._as_dict())

    def get(self, key: str, default: Any = None) -> Any:
        """``dict.get`` of the 0.2 dict (deprecated)."""
        self._warn(f".get({key!r})")
        return self._as_dict().get(key, default)

    def keys(self) -> Any:
        """``dict.keys`` of the 0.2 dict (deprecated)."""
        self._warn(".keys()")
        return self._as_dict().keys()
