"""`chaindyn.load_scenario`: the Simulation that `chaindyn simulate` runs, from the same loader —
its run gives the states of the command's log, bit for bit; refusals are the command's one
line as a ValueError."""

import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest

import chaindyn
from chaindyn.cli import run as chaindyn_cli

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


def shortened(tmp_path: Path, name: str, duration: float) -> Path:
    """The example `name` with a shorter run, written beside a copy of nothing else (the
    shipped examples name shipped models only)."""
    text = (EXAMPLES / name).read_text()
    lines = [f"duration = {duration}" if line.startswith("duration = ") else line for line in text.splitlines()]
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def cli_log(tmp_path: Path, scenario: Path) -> "chaindyn.Log":
    out = tmp_path / (scenario.stem + ".mcap")
    assert chaindyn_cli(["simulate", str(scenario), "--out", str(out), "--quiet"]) == 0
    return chaindyn.read_log(out)


@pytest.mark.parametrize("name", ["lift.toml", "ur5_box.toml", "lift_patch_friction.toml", "load_shift.toml"])
def test_the_loaded_simulation_gives_the_states_of_the_log(tmp_path: Path, name: str) -> None:
    scenario = shortened(tmp_path, name, 1.0)
    log = cli_log(tmp_path, scenario)
    sim, duration = chaindyn.load_scenario(scenario)
    assert isinstance(sim, chaindyn.Simulation)
    assert duration == 1.0
    rec = sim.run(duration)
    arms = ["arm1", "arm2"]  # the examples' names, in the order of their [[arm]] tables
    q = np.hstack([log[f"/{a}/joint_states"]["position"] for a in arms])
    qd = np.hstack([log[f"/{a}/joint_states"]["velocity"] for a in arms])
    tau = np.hstack([log[f"/{a}/joint_states"]["effort"] for a in arms])
    assert rec.q.shape == q.shape and q.shape[0] == 101, (rec.q.shape, q.shape)
    # Bit for bit: the log's JSON numbers are the shortest round-trip forms.
    np.testing.assert_array_equal(rec.q, q)
    np.testing.assert_array_equal(rec.qd, qd)
    np.testing.assert_array_equal(rec.tau, tau)
    np.testing.assert_array_equal(rec.eps[:, :3], log["/internal_wrench"]["force"])


def test_the_loaded_simulation_pickles_and_names_its_parts(tmp_path: Path) -> None:
    scenario = shortened(tmp_path, "ur5_box.toml", 0.2)
    sim, duration = chaindyn.load_scenario(scenario)
    copy = pickle.loads(pickle.dumps(sim))
    a, b = sim.run(duration), copy.run(duration)
    np.testing.assert_array_equal(a.q, b.q)
    # The controller is the scenario's decoupled controller, from the solved q0.
    ctrl = sim.controller
    assert isinstance(ctrl, chaindyn.DecoupledController)
    assert a.q.shape[1] == 12


def test_warnings_are_python_warnings(tmp_path: Path) -> None:
    text = (EXAMPLES / "lift.toml").read_text().replace("translation = [0.0, 0.0, 0.2]", "translation = [0.0, 0.0, 1.5]", 1)
    path = tmp_path / "high.toml"
    path.write_text(text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chaindyn.load_scenario(path)
    messages = [str(w.message) for w in caught if issubclass(w.category, UserWarning)]
    assert any(m.startswith('the reference leaves arm "arm1"\'s reach at t = ') for m in messages), messages
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        chaindyn.load_scenario(EXAMPLES / "lift.toml")  # nothing to warn about


def cli_error(tmp_path: Path, scenario: Path) -> str:
    """The command's one `error:` line for `scenario`, without its prefix."""
    import subprocess
    import sys

    o = subprocess.run([sys.executable, "-m", "chaindyn.cli", "simulate", str(scenario), "--out", str(tmp_path / "x.mcap"), "--quiet"], capture_output=True, text=True)
    assert o.returncode == 1, o.stderr
    lines = o.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), o.stderr
    return lines[0][len("error: "):]


def test_refusals_are_the_commands_line_as_value_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text((EXAMPLES / "lift.toml").read_text().replace("mass = 2.0", "mass = -2.0", 1))
    unknown = tmp_path / "unknown.toml"
    unknown.write_text((EXAMPLES / "lift.toml").read_text().replace("[object]", "[object]\ncolour = 3", 1))
    missing = tmp_path / "missing.toml"
    for path, needle in [(bad, "object.mass"), (unknown, "colour"), (missing, "missing.toml")]:
        with pytest.raises(ValueError) as e:
            chaindyn.load_scenario(path)
        assert str(e.value) == cli_error(tmp_path, path)
        assert needle in str(e.value)
    with pytest.raises(ValueError, match="contact scenario"):
        chaindyn.load_scenario(EXAMPLES / "plate_circle.toml")
    with pytest.raises(TypeError):
        chaindyn.load_scenario(3)  # type: ignore[arg-type]


def test_the_console_command_resolves(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    """`chaindyn resolve` through the Python console command (the Rust command's parser)."""
    scenario = shortened(tmp_path, "ur5_box.toml", 0.2)
    assert chaindyn_cli(["resolve", str(scenario)]) == 0
    resolved = capfd.readouterr().out
    assert resolved.count("\nq0 = [") == 2, resolved
    frozen = tmp_path / "frozen.toml"
    frozen.write_text(resolved)
    a, b = chaindyn.load_scenario(scenario)[0].run(0.2), chaindyn.load_scenario(frozen)[0].run(0.2)
    np.testing.assert_array_equal(a.q, b.q)
    assert chaindyn_cli(["resolve", str(tmp_path / "missing.toml")]) == 1
    assert capfd.readouterr().err.startswith("error: ")


def test_a_urdf_file_relative_to_the_scenario(tmp_path: Path) -> None:
    """An arm from a URDF file beside the scenario: the same states as the log, and the
    simulation pickles with the file's text (the file may be gone by then)."""
    (tmp_path / "my_panda.urdf").write_text((ROOT / "models" / "panda.urdf").read_text())
    scenario = shortened(tmp_path, "lift.toml", 0.3)
    scenario.write_text(scenario.read_text().replace('model = "panda"', 'urdf = "my_panda.urdf"'))
    assert scenario.read_text().count('urdf = "my_panda.urdf"') == 2
    log = cli_log(tmp_path, scenario)
    sim, duration = chaindyn.load_scenario(scenario)
    (tmp_path / "my_panda.urdf").unlink()
    copy = pickle.loads(pickle.dumps(sim))
    q = np.hstack([log[f"/arm{i}/joint_states"]["position"] for i in (1, 2)])
    np.testing.assert_array_equal(sim.run(duration).q, q)
    np.testing.assert_array_equal(copy.run(duration).q, q)
