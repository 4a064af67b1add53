"""hil.bus.config: explicit arguments, per-context environment and can.conf, the udsbus default."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import tempfile
from pathlib import Path

import can
import can.util
import pytest

from hil.bus import config as busconfig
from hil.bus.udsbus import paths

CAN_ENV_PREFIXES = ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG")


@pytest.fixture
def clean_config(monkeypatch, tmp_path):
    """No CAN_* variables, no can.rc, and can.conf read only from a file of this test."""
    for name in list(os.environ):
        if name.startswith(CAN_ENV_PREFIXES):
            monkeypatch.delenv(name)
    monkeypatch.setattr(can, "rc", {})
    conf = tmp_path / "can.conf"
    monkeypatch.setattr(can.util, "CONFIG_FILES", [str(conf)])
    return conf


@pytest.fixture
def captured(monkeypatch):
    """Replace can.Bus by a recorder of its keyword arguments."""
    calls = []
    monkeypatch.setattr(can, "Bus", lambda **kw: calls.append(kw) or kw)
    return calls


def test_nothing_configured_opens_udsbus_vcan0(clean_config, monkeypatch):
    base = Path(tempfile.mkdtemp(prefix="udsb-", dir="/tmp"))
    monkeypatch.setenv(paths.DIR_ENV, str(base / "bus"))
    monkeypatch.setenv("HIL_UDSBUS_HUB_IDLE_S", "0.3")
    hub_pid = None
    try:
        with busconfig.open_bus(busconfig.PLANT) as bus:
            assert bus.channel_info.startswith("udsbus vcan0")
            hub_pid = bus.hub_pid
    finally:
        if hub_pid is not None:
            try:
                os.kill(hub_pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        subprocess.run(["rm", "-rf", str(base)], check=False)


def test_default_is_udsbus_vcan0(clean_config):
    assert busconfig.bus_config(busconfig.PLANT) == {"interface": "udsbus", "channel": "vcan0"}


def test_per_context_environment_moves_one_side_only(clean_config, monkeypatch):
    monkeypatch.setenv("CAN_INTERFACE_ECU", "socketcan")
    monkeypatch.setenv("CAN_CHANNEL_ECU", "ecu-net")
    monkeypatch.setenv("CAN_BITRATE_ECU", "500000")
    assert busconfig.bus_config(busconfig.ECU) == {
        "interface": "socketcan",
        "channel": "ecu-net",
        "bitrate": 500000,
    }
    assert busconfig.bus_config(busconfig.PLANT) == {"interface": "udsbus", "channel": "vcan0"}


def test_global_environment_applies_to_every_context(clean_config, monkeypatch):
    monkeypatch.setenv("CAN_INTERFACE", "socketcan")
    monkeypatch.setenv("CAN_CHANNEL", "shared")
    for context in busconfig.CONTEXTS:
        assert busconfig.bus_config(context) == {"interface": "socketcan", "channel": "shared"}


def test_context_variable_beats_the_global_one(clean_config, monkeypatch):
    monkeypatch.setenv("CAN_INTERFACE", "socketcan")
    monkeypatch.setenv("CAN_CHANNEL", "shared")
    monkeypatch.setenv("CAN_CHANNEL_PLANT", "vcan2")
    monkeypatch.setenv("CAN_INTERFACE_PLANT", "udsbus")
    assert busconfig.bus_config(busconfig.PLANT) == {"interface": "udsbus", "channel": "vcan2"}


def test_can_conf_sections_per_context(clean_config):
    clean_config.write_text(
        "[default]\ninterface = socketcan\nchannel = dflt\n\n"
        "[PLANT]\ninterface = udsbus\nchannel = vcan1\n\n"
        "[ECU]\nchannel = ecu\nfd = True\ndata_bitrate = 2000000\n"
    )
    assert busconfig.bus_config(busconfig.PLANT) == {"interface": "udsbus", "channel": "vcan1"}
    assert busconfig.bus_config(busconfig.ECU) == {
        "interface": "socketcan",
        "channel": "ecu",
        "fd": True,
        "data_bitrate": 2000000,
    }


def test_explicit_arguments_win(clean_config, monkeypatch):
    monkeypatch.setenv("CAN_INTERFACE_ECU", "socketcan")
    monkeypatch.setenv("CAN_CHANNEL_ECU", "ecu-net")
    config = busconfig.bus_config(
        busconfig.ECU, interface="udsbus", channel="vcan4", receive_own_messages=True
    )
    assert config == {"interface": "udsbus", "channel": "vcan4", "receive_own_messages": True}


def test_a_configured_channel_without_interface_stays_on_udsbus(clean_config, monkeypatch):
    monkeypatch.setenv("CAN_CHANNEL_PLANT", "vcan7")
    assert busconfig.bus_config(busconfig.PLANT) == {"interface": "udsbus", "channel": "vcan7"}


def test_unknown_interface_is_refused_with_python_cans_reason(clean_config, monkeypatch):
    monkeypatch.setenv("CAN_INTERFACE_ECU", "no-such-interface")
    with pytest.raises(busconfig.BusConfigError, match='Unknown interface type "no-such-interface"'):
        busconfig.open_bus(busconfig.ECU)


def test_add_bus_arguments_leave_unset_options_to_the_configuration(clean_config, captured, monkeypatch):
    parser = argparse.ArgumentParser()
    busconfig.add_bus_arguments(parser)
    monkeypatch.setenv("CAN_INTERFACE_ECU", "socketcan")
    args = parser.parse_args([])
    busconfig.open_bus_from_args(busconfig.ECU, args)
    assert captured[-1] == {"interface": "socketcan", "channel": None}

    args = parser.parse_args(
        ["-i", "udsbus", "-c", "vcan1", "-b", "500000", "--fd", "--data-bitrate", "2000000"]
    )
    busconfig.open_bus_from_args(busconfig.ECU, args)
    assert captured[-1] == {
        "interface": "udsbus",
        "channel": "vcan1",
        "bitrate": 500000,
        "fd": True,
        "data_bitrate": 2000000,
    }


def test_add_bus_arguments_with_prefix_for_two_buses(clean_config, captured):
    parser = argparse.ArgumentParser()
    busconfig.add_bus_arguments(parser, prefix="plant")
    busconfig.add_bus_arguments(parser, prefix="ecu")
    args = parser.parse_args(
        ["--plant-channel", "vcan0", "--ecu-interface", "socketcan", "--ecu-channel", "x"]
    )
    busconfig.open_bus_from_args(busconfig.PLANT, args, prefix="plant")
    busconfig.open_bus_from_args(busconfig.ECU, args, prefix="ecu")
    assert captured == [
        {"interface": "udsbus", "channel": "vcan0"},
        {"interface": "socketcan", "channel": "x"},
    ]


def test_fallback_arguments_match_python_cans(clean_config):
    parser = argparse.ArgumentParser()
    busconfig._add_bus_arguments_fallback(parser, None)
    args = parser.parse_args(
        ["-i", "udsbus", "-c", "vcan1", "-b", "500000", "--fd", "--data-bitrate", "2000000"]
    )
    assert vars(args) == {
        "interface": "udsbus",
        "channel": "vcan1",
        "bitrate": 500000,
        "fd": True,
        "data_bitrate": 2000000,
    }
    assert vars(parser.parse_args([])) == {}


# --- configurations refused for every node and for hil run ----------------------------------------


@pytest.mark.parametrize("context", busconfig.CONTEXTS)
def test_python_can_virtual_is_refused_whatever_names_it(clean_config, monkeypatch, context):
    with pytest.raises(busconfig.BusConfigError, match="one process only"):
        busconfig.bus_config(context, interface="virtual")
    monkeypatch.setenv(f"CAN_INTERFACE_{context}", "virtual")
    with pytest.raises(busconfig.BusConfigError, match="virtual"):
        busconfig.bus_config(context)


def test_without_a_node_context_virtual_is_the_callers_choice(clean_config):
    """The faultbus wrapper opened in one process (no node context) may wrap python-can's virtual."""
    assert busconfig.bus_config(None, interface="virtual", channel="x")["interface"] == "virtual"


def test_an_unknown_interface_in_the_environment_is_an_input_error(clean_config, monkeypatch):
    monkeypatch.setenv("CAN_INTERFACE_PLANT", "nosuch")
    with pytest.raises(busconfig.BusConfigError, match='PLANT bus: Unknown interface type "nosuch"'):
        busconfig.bus_config(busconfig.PLANT)
    assert busconfig.bus_config(busconfig.ECU)["interface"] == busconfig.DEFAULT_INTERFACE


def test_a_config_variable_that_is_not_json_is_an_input_error(clean_config, monkeypatch):
    monkeypatch.setenv("CAN_CONFIG_ECU", "{not json")
    with pytest.raises(busconfig.BusConfigError, match="ECU bus"):
        busconfig.bus_config(busconfig.ECU)


def test_bus_config_errors_are_value_errors_and_cli_errors():
    from hil.errors import CliError

    assert issubclass(busconfig.BusConfigError, ValueError)
    assert issubclass(busconfig.BusConfigError, CliError)


@pytest.mark.parametrize("interface", ["virtual", "nosuch"])
def test_nodes_refuse_a_bus_before_running_and_leave_no_file(
    clean_config, monkeypatch, tmp_path, capsys, interface
):
    from hil.nodes import ecu_node, plant_node

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("CAN_INTERFACE", interface)
    assert ecu_node.main(["--stats", "ecu.json", "--events", "ev.jsonl"]) == 2
    err = capsys.readouterr()
    assert ecu_node.READY_LINE not in err.out  # refused before it says it is on the bus
    assert err.err.startswith("ecu: error: the ECU bus") and len(err.err.splitlines()) == 1
    assert plant_node.main(["--scenario", "roll", "--quiet"]) == 2  # its trace: ./truth.csv
    err = capsys.readouterr().err
    assert err.startswith("plant: error: the PLANT bus") and len(err.splitlines()) == 1
    assert not list(tmp_path.iterdir())  # no truth.csv, no stats, no events


def test_nodes_refuse_virtual_given_as_an_option(clean_config, monkeypatch, tmp_path, capsys):
    from hil.nodes import ecu_node, plant_node

    monkeypatch.chdir(tmp_path)
    assert ecu_node.main(["-i", "virtual"]) == 2
    assert ecu_node.READY_LINE not in capsys.readouterr().out
    assert plant_node.main(["-i", "virtual", "--quiet"]) == 2
    assert "one process only" in capsys.readouterr().err
    assert not (tmp_path / "truth.csv").exists()


@pytest.mark.parametrize("option", ["--trace", "--stats"])
def test_the_plant_refuses_an_output_that_is_a_directory_before_running(tmp_path, capsys, option):
    from hil.nodes import plant_node

    argv = ["--scenario", "roll", "--quiet", "--trace", str(tmp_path / "t.csv"), option, str(tmp_path)]
    assert plant_node.main(argv) == 2
    assert capsys.readouterr().err.strip() == f"plant: error: {option}: {tmp_path}: Is a directory"
    assert list(tmp_path.iterdir()) == []
