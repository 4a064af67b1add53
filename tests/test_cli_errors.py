"""The ``hil`` command's error boundary: user input is one line and exit status 2, a bug a traceback."""

from __future__ import annotations

import os

import pytest

from hil.cli import main as cli
from hil.errors import CliError, InputError, InputFileError, RunFailed

SHORT = 'name = "short"\nduration_s = 0.6\nspeed_kmh = 20.0\n'
DEEP = 5000


def _one_line(err: str, command: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"hil {command}: error: ")
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture()
def deep_toml(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text(SHORT + "description = " + "[" * DEEP + "]" * DEEP + "\n")
    return path


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--scenario", "{toml}", "--out", "{out}"],
        ["sim", "--scenario", "{toml}", "--out", "{out}", "--quiet"],
        ["fmu", "--scenario", "{toml}", "--out", "{out}"],
        ["vectors", "--scenario", "{toml}", "--out", "{out}"],
    ],
    ids=lambda a: a[0],
)
def test_a_scenario_nested_thousands_deep_is_one_line(deep_toml, tmp_path, capsys, argv):
    out = tmp_path / "o"
    argv = [a.format(toml=deep_toml, out=out) for a in argv]
    assert cli.main(argv) == 2
    line = _one_line(capsys.readouterr().err, argv[0])
    assert "nested too deep" in line and str(deep_toml) in line
    assert not out.exists()


def test_an_unknown_interface_in_the_environment_is_one_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("CAN_INTERFACE_PLANT", "nosuch")
    out = tmp_path / "o"
    assert cli.main(["run", "--scenario", "roll", "--out", str(out)]) == 2
    line = _one_line(capsys.readouterr().err, "run")
    assert 'PLANT bus: Unknown interface type "nosuch"' in line
    assert not out.exists()


def test_an_output_that_is_a_file_names_the_path_without_errno(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("mine\n")
    assert cli.main(["vectors", "--out", str(taken)]) == 2
    assert _one_line(capsys.readouterr().err, "vectors") == f"hil vectors: error: {taken}: File exists"
    assert taken.read_text() == "mine\n"


def test_a_bad_hub_channel_is_one_line_and_status_2(capsys):
    assert cli.main(["bus", "-c", "../x"]) == 2
    assert "invalid udsbus channel '../x'" in _one_line(capsys.readouterr().err, "bus")


def _failing_busload(exc: BaseException):
    def run(args):
        raise exc

    return run


@pytest.mark.parametrize(
    ("exc", "status", "text"),
    [
        (CliError("plain"), 2, "plain"),
        (InputError("bad value"), 2, "bad value"),
        (InputFileError("x.dbc: no such file"), 2, "x.dbc: no such file"),
        (RunFailed("node died"), 1, "node died"),
        (IsADirectoryError(21, os.strerror(21), "/some/dir"), 2, f"/some/dir: {os.strerror(21)}"),
        (PermissionError(13, os.strerror(13), "f.json"), 2, f"f.json: {os.strerror(13)}"),
    ],
)
def test_the_boundary_turns_the_users_errors_into_one_line(monkeypatch, capsys, exc, status, text):
    from hil.cli import busload

    monkeypatch.setattr(busload, "_do_busload", _failing_busload(exc))
    assert cli.main(["busload"]) == status
    assert capsys.readouterr().err == f"hil busload: error: {text}\n"


@pytest.mark.parametrize("exc", [ValueError("a bug"), KeyError("a bug"), TypeError("a bug")])
def test_any_other_exception_is_a_bug_and_keeps_its_traceback(monkeypatch, exc):
    from hil.cli import busload

    monkeypatch.setattr(busload, "_do_busload", _failing_busload(exc))
    with pytest.raises(type(exc)):
        cli.main(["busload"])


def test_input_errors_are_also_the_builtins_they_resemble():
    assert issubclass(InputError, ValueError) and issubclass(InputError, CliError)
    assert issubclass(InputFileError, OSError) and issubclass(InputFileError, CliError)
    assert str(InputFileError("a.log: is a directory")) == "a.log: is a directory"


@pytest.mark.parametrize(
    ("name", "text", "says"),
    [
        ("db.toml", 'name = "x"\n', "expected database format"),
        ("db.dbc", 'VERSION "x"\nBO_ garbage\n', "Invalid syntax at line 2"),
        ("db.dbc", b"\xff\xfe\x00".decode("latin-1"), "db.dbc: "),
    ],
)
def test_a_database_that_is_not_one_is_one_line(tmp_path, capsys, name, text, says):
    db = tmp_path / name
    db.write_text(text, encoding="latin-1")
    assert cli.main(["busload", "--dbc", str(db)]) == 2
    line = _one_line(capsys.readouterr().err, "busload")
    assert says in line and str(db) in line


@pytest.mark.parametrize(
    ("variable", "value", "says"),
    [
        ("CAN_CONFIG", "{not json", "configuration that is not valid"),
        ("CAN_CONFIG_ECU", "[1,", "configuration that is not valid"),
        ("CAN_INTERFACE_ECU", "virtual", "one process only"),
        ("HIL_NODE_CPUS", "abc", "HIL_NODE_CPUS: expected auto, off or a comma list"),
    ],
)
def test_a_bad_environment_variable_is_refused_before_anything_runs(
    monkeypatch, tmp_path, capsys, variable, value, says
):
    monkeypatch.setenv(variable, value)
    out = tmp_path / "o"
    assert cli.main(["run", "--scenario", "roll", "--out", str(out), "--quiet"]) == 2
    assert says in _one_line(capsys.readouterr().err, "run")
    assert not out.exists()


@pytest.mark.parametrize("command", ["run", "sim"])
@pytest.mark.parametrize("kind", ["directory", "fifo", "not utf-8"])
def test_a_scenario_path_that_is_no_scenario_file_is_one_line(tmp_path, capsys, command, kind):
    path = tmp_path / "s.toml"
    if kind == "directory":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        path.write_bytes(b"name = \xff\n")
    out = tmp_path / "o"
    assert cli.main([command, "--scenario", str(path), "--out", str(out)]) == 2
    line = _one_line(capsys.readouterr().err, command)
    assert str(path) in line
    assert {"directory": "is a directory", "fifo": "not a regular file", "not utf-8": "cannot read"}[
        kind
    ] in line
    assert not out.exists()


@pytest.mark.parametrize("option", ["--stats", "--events"])
def test_the_ecu_node_refuses_an_output_that_is_a_directory_before_ready(tmp_path, capsys, option):
    from hil.nodes import ecu_node

    assert ecu_node.main([option, str(tmp_path)]) == 2
    err = capsys.readouterr()
    assert ecu_node.READY_LINE not in err.out
    assert err.err.strip() == f"ecu: error: {option}: {tmp_path}: Is a directory"
