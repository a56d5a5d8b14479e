"""Comparison of sweep results tables (pyarrow), for the local and Ray backend tests."""

from __future__ import annotations


def same_cell(u, v) -> bool:
    """Equal cells, NaN equal to NaN (a run's figures it never had, such as the time of a slip
    that did not happen, are NaN)."""
    return u == v or (u != u and v != v)


def same_table(a, b) -> bool:
    """Equal schemas and cells (:func:`same_cell`)."""
    if a.schema != b.schema:
        return False
    for name in a.column_names:
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        if len(x) != len(y) or not all(same_cell(u, v) for u, v in zip(x, y)):
            return False
    return True
