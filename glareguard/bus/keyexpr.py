"""Zenoh key-expression matching for the in-memory transport (``*`` = one chunk, ``**`` = any chunks)."""

from __future__ import annotations

from functools import lru_cache


def _match(expr: tuple[str, ...], key: tuple[str, ...]) -> bool:
    if not expr:
        return not key
    head, rest = expr[0], expr[1:]
    if head == "**":
        return any(_match(rest, key[i:]) for i in range(len(key) + 1))
    if not key:
        return False
    return (head == "*" or head == key[0]) and _match(rest, key[1:])


@lru_cache(maxsize=1024)
def intersects(expr: str, key: str) -> bool:
    """Whether the concrete ``key`` is matched by ``expr`` (the wildcards are chunk-wise, as in Zenoh)."""
    return _match(tuple(expr.split("/")), tuple(key.split("/")))
