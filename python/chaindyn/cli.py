"""The ``chaindyn`` console command (installed by ``pip install .``).

    chaindyn simulate [SCENARIO.toml] --out run.mcap [--quiet] [--strict]
    chaindyn recover run.mcap.partial [--out run.mcap]
    chaindyn default-scenario
    chaindyn resolve SCENARIO.toml
    chaindyn plot run.mcap [--out DIR] [--times T1,T2,…]
    chaindyn plot SWEEP_DIR [--metric M] [--x KEY] [--y KEY] [--lines]
    chaindyn sweep SWEEP.toml --out DIR [--threads N] [--quiet]
    chaindyn sweep SWEEP.toml --out DIR --ray [ADDRESS] [--chunk N] [--quiet] [--verbose]

It runs the same code as the Rust binary (``cargo run --release -p chaindyn-cli -- …``), except
``plot``, which is Python's (``chaindyn.plot``, the ``plot`` extra: matplotlib), and ``sweep
--ray``, the Ray backend of :func:`chaindyn.sweep` (the ``ray`` extra).
"""

from __future__ import annotations

import sys
from typing import Any

from ._chaindyn import _ray_sweep_args, cli_main


def run(args: "list[str]") -> int:
    """Run ``chaindyn`` with the command-line arguments ``args`` (without the program name) in
    this process, as the console command would, and return its exit status: 0 done, 1 a
    failure (a bad scenario, a diverged run, a Ray cluster that cannot be reached), 2 a usage
    error, 3 a check of the scenario's ``[checks]`` table failed under ``--strict`` (the log is
    complete), 130 interrupted."""
    if args[:1] == ["plot"]:
        from .plot import main as plot_main

        return plot_main(args[1:])
    if args[:1] == ["sweep"]:
        # The Rust command's parser reads the options (one definition of them); a sweep with
        # --ray runs here, on the Ray backend.
        parsed = _ray_sweep_args(["chaindyn", *args])
        if isinstance(parsed, tuple):
            code, text = parsed
            print(text, end="" if text.endswith("\n") else "\n", file=sys.stderr if code else sys.stdout)
            return int(code)
        # The package writes a sweep's tables with pyarrow: without it, one error line before
        # anything runs.
        try:
            from ._tables import require

            require()
        except ImportError as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
        if parsed is not None:
            return _sweep_on_ray(parsed)
    return int(cli_main(["chaindyn", *args]))


def _sweep_on_ray(a: "dict[str, Any]") -> int:
    """``chaindyn sweep SWEEP.toml --out DIR --ray [ADDRESS]``: the Ray backend. A failure is
    one ``error:`` line (the whole traceback first with ``--verbose``), exit 1; Ctrl-C or
    SIGTERM, exit 130; the finished rows are kept in both cases."""
    import signal
    import traceback

    from ._sweep_ray import RayConnectError, RaySweepFailed
    from .sweeps import sweep

    address = a["address"] or None
    resume = " ".join(["chaindyn", "sweep", _quoted(a["sweep"]), "--out", _quoted(a["out"]), "--ray"] + ([_quoted(address)] if address else []))

    def terminate(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, terminate) if threading_is_main() else None
    try:
        sweep(a["sweep"], a["out"], quiet=a["quiet"], backend="ray", address=address, chunk=a["chunk"])
    except (ValueError, RayConnectError) as e:
        if a["verbose"]:
            traceback.print_exc()
        print(f"error: {e}", file=sys.stderr)
        _silence_abandoned_connect()
        return 1
    except RaySweepFailed as e:
        if a["verbose"]:
            traceback.print_exc()
        print(f"error: {e}; run `{resume}` to finish it", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"interrupted: the finished rows are kept in '{a['out']}'; run `{resume}` to finish", file=sys.stderr)
        _silence_abandoned_connect()
        return 130
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)
    return 0


def _silence_abandoned_connect() -> None:
    """After an abandoned ``ray.init`` (its thread still retrying in the background until the
    process exits), send what Ray's core still writes to stderr to /dev/null, so that the
    command's last line stays its one error line."""
    import os
    import threading

    if any(t.name == "chaindyn-ray-connect" and t.is_alive() for t in threading.enumerate()):
        sys.stderr.flush()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)
        os.close(devnull)


def threading_is_main() -> bool:
    """Whether this is the main thread (where signal handlers can be set)."""
    import threading

    return threading.current_thread() is threading.main_thread()


def _quoted(word: Any) -> str:
    """``word`` as one shell word."""
    import shlex

    return shlex.quote(str(word))


def main() -> None:
    """The console command's entry point: ``run(sys.argv[1:])``, its status as the exit code."""
    sys.exit(run(sys.argv[1:]))


if __name__ == "__main__":
    main()
