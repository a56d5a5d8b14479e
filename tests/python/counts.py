"""The count rule of the random and property tests (the Python side of the Rust fuzzers'
`cases` in tests/rust/support/fuzz.rs): the normal suite runs a small count of every kind of
case, `CHAINDYN_LONG=1` the long count, and a test's own variable, when it has one and it is
set, any count."""

from __future__ import annotations

import os


def long() -> bool:
    """`CHAINDYN_LONG=1` is set: the long counts run."""
    return os.environ.get("CHAINDYN_LONG", "").strip() == "1"


def cases(default: int, long_count: int, var: str | None = None) -> int:
    """The number of cases: `var` from the environment if given and set, else `long_count`
    with `CHAINDYN_LONG=1`, else `default`."""
    if var is not None and os.environ.get(var, "").strip():
        return int(os.environ[var])
    return long_count if long() else default
