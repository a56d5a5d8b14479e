"""pytest configuration: the helper modules next to this file are importable, and the
largest errors seen against Pinocchio are printed at the end of the run (with pytest-xdist, each
worker sends its own to the controller, which merges them)."""

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import checks  # noqa: E402


def pytest_sessionfinish(session, exitstatus):
    workeroutput = getattr(session.config, "workeroutput", None)
    if workeroutput is not None:  # an xdist worker
        workeroutput["chaindyn_max_errors"] = dict(checks.MAX_ERRORS)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    for qty, (abs_err, rel_err, where) in getattr(node, "workeroutput", {}).get("chaindyn_max_errors", {}).items():
        checks._record(qty, abs_err, rel_err, where)


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if not checks.MAX_ERRORS:
        return
    tr = terminalreporter
    tr.section("largest errors vs Pinocchio (max abs error; error / tolerance)")
    for qty in sorted(checks.MAX_ERRORS):
        abs_err, rel_err, where = checks.MAX_ERRORS[qty]
        tr.write_line(f"{qty:20s} abs {abs_err:9.2e}  err/tol {rel_err:9.2e}  ({where})")
