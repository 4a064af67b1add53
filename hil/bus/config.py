"""Open the plant's or the ECU's CAN bus through python-can's configuration, per context.

Each side of the HIL has a configuration context of its own, ``PLANT`` or ``ECU``.
``open_bus(context)`` takes, for every setting, the first of:

1. the explicit arguments (``interface=``, ``channel=``, other keyword arguments),
2. python-can's per-context sources: ``can.rc``, the environment variables
   ``CAN_INTERFACE_<CTX>``, ``CAN_CHANNEL_<CTX>``, ``CAN_BITRATE_<CTX>`` and
   ``CAN_CONFIG_<CTX>`` (a JSON object), then the global ``CAN_INTERFACE``,
   ``CAN_CHANNEL``, ``CAN_BITRATE``, ``CAN_CONFIG``, then the section ``[<CTX>]`` and
   then ``[default]`` of ``can.conf`` (``~/can.conf``, ``/etc/can.conf``, ``~/.can``,
   ``~/.canrc``) - all of it is ``can.util.load_config(context=CTX)``,
3. when no source names an interface at all: the ``udsbus`` interface on ``vcan0``.

So ``CAN_INTERFACE_ECU=socketcan CAN_CHANNEL_ECU=can0`` moves the ECU side to a real
bus while the plant stays on whatever it was given, and a ``can.conf`` such as::

    [PLANT]
    interface = udsbus
    channel = vcan0

    [ECU]
    interface = pcan
    channel = PCAN_USBBUS1
    fd = True

configures both without touching the command lines.

A configuration that names an interface python-can does not know, carries a
``CAN_CONFIG_<CTX>`` that is not JSON, or names python-can's ``virtual`` interface (its
buses meet only inside one process, and the plant, the ECU and ``hil run``'s logger are
separate processes) is refused by :func:`bus_config` with a :class:`BusConfigError`, the
same for every node and for ``hil run``.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # python-can is imported where a bus is configured: ``hil --help`` loads none
    import can

from hil.errors import InputError

PLANT = "PLANT"
ECU = "ECU"
CONTEXTS = (PLANT, ECU)
DEFAULT_INTERFACE = "udsbus"
DEFAULT_CHANNEL = "vcan0"
#: Namespace attributes that ``add_bus_arguments`` defines and ``open_bus_from_args`` reads.
BUS_ARGUMENTS = ("interface", "channel", "bitrate", "fd", "data_bitrate", "timing", "bus_kwargs")
#: Interfaces whose buses do not reach another process: refused for every context.
IN_PROCESS_INTERFACES = ("virtual",)


class BusConfigError(InputError):
    """A node's bus configuration that cannot work: an unknown or in-process interface, bad JSON."""


def interface_configured(context: str, config_file=None) -> bool:
    """True if any of ``load_config``'s sources names an interface for ``context``."""
    import can
    import can.util

    try:
        sources = (
            can.rc,
            can.util.load_environment_config(context),
            can.util.load_environment_config(),
            can.util.load_file_config(config_file, context),
            can.util.load_file_config(config_file),
        )
    except ValueError as exc:  # CAN_CONFIG_<CTX> or CAN_CONFIG that is not JSON
        raise BusConfigError(f"the {context} bus: a configuration that is not valid: {exc}") from None
    return any(source.get("interface") or source.get("bustype") for source in sources)


def bus_config(
    context: str | None,
    *,
    interface: str | None = None,
    channel: Any = None,
    config_file=None,
    **kw: Any,
) -> dict[str, Any]:
    """The configuration ``open_bus`` would pass to ``can.Bus`` (``None`` values ignored).

    A node's bus (``context`` one of the nodes' or ``hil run``'s, not ``None``) may not be an
    in-process interface (:data:`IN_PROCESS_INTERFACES`): the nodes are processes of their
    own. Without a context (the ``faultbus`` wrapper opened in one process, as python-can's
    own interfaces are) any interface is the caller's choice.
    """
    import can.util

    explicit = {key: value for key, value in kw.items() if value is not None}
    if interface is not None:
        explicit["interface"] = interface
    if channel is not None:
        explicit["channel"] = channel
    try:
        if "interface" not in explicit and not interface_configured(context, config_file):
            explicit["interface"] = DEFAULT_INTERFACE
        config = dict(can.util.load_config(path=config_file, config=explicit, context=context))
    except can.CanInterfaceNotImplementedError as exc:
        raise BusConfigError(f"the {context} bus: {exc} ({_SOURCES})") from None
    except ValueError as exc:  # CAN_CONFIG_<CTX> or CAN_CONFIG that is not JSON
        raise BusConfigError(f"the {context} bus: a configuration that is not valid: {exc}") from None
    interface = config.get("interface")
    if context is not None and interface in IN_PROCESS_INTERFACES:
        raise BusConfigError(
            f"the {context} bus is python-can's '{interface}' interface, which connects the buses of "
            "one process only: the plant, the ECU and the run's logger are separate processes and "
            "would never hear each other; use udsbus (the default) or a real interface"
        )
    if interface == DEFAULT_INTERFACE and config.get("channel") is None:
        config["channel"] = DEFAULT_CHANNEL
    return config


_SOURCES = "set by -i, CAN_INTERFACE_<CONTEXT>, CAN_INTERFACE, can.conf or can.rc"


def open_bus(
    context: str,
    *,
    interface: str | None = None,
    channel: Any = None,
    config_file=None,
    **kw: Any,
) -> can.BusABC:
    """Open the bus of ``context`` (``PLANT``, ``ECU``); see the module docstring for the order."""
    import can

    config = bus_config(context, interface=interface, channel=channel, config_file=config_file, **kw)
    return can.Bus(**config)


def add_bus_arguments(parser: argparse.ArgumentParser, *, prefix: str | None = None) -> None:
    """Add ``-i/--interface``, ``-c/--channel``, ``-b/--bitrate``, ``--fd``, ``--data-bitrate``.

    These are python-can's own options (``can.cli.add_bus_arguments``: also ``--timing``
    and ``--bus-kwargs``); an option not given stays absent from the namespace, so the
    configuration decides. With ``prefix="ecu"`` they are ``--ecu-interface`` and so on.
    """
    try:
        from can.cli import add_bus_arguments as can_add_bus_arguments
    except ImportError:  # python-can < 4.5
        _add_bus_arguments_fallback(parser, prefix)
    else:
        can_add_bus_arguments(parser, prefix=prefix)


def _add_bus_arguments_fallback(parser: argparse.ArgumentParser, prefix: str | None) -> None:
    group = parser.add_argument_group(f"bus arguments ({prefix})" if prefix else "bus arguments")

    def flags(long: str, short: str | None) -> list[str]:
        if prefix:
            return [f"--{prefix}-{long}"]
        return [f"-{short}", f"--{long}"] if short else [f"--{long}"]

    def dest(name: str) -> str:
        return f"{prefix}_{name}" if prefix else name

    suppress = argparse.SUPPRESS
    group.add_argument(*flags("channel", "c"), dest=dest("channel"), default=suppress, help="bus channel")
    group.add_argument(
        *flags("interface", "i"), dest=dest("interface"), default=suppress, help="python-can interface"
    )
    group.add_argument(
        *flags("bitrate", "b"), dest=dest("bitrate"), type=int, default=suppress, help="bit rate"
    )
    group.add_argument(
        *flags("fd", None), dest=dest("fd"), action="store_true", default=suppress, help="CAN FD"
    )
    group.add_argument(
        *flags("data-bitrate", None),
        dest=dest("data_bitrate"),
        type=int,
        default=suppress,
        help="FD data bit rate",
    )


def open_bus_from_args(
    context: str, args: argparse.Namespace, *, prefix: str | None = None, **kw: Any
) -> can.BusABC:
    """``open_bus(context, ...)`` with the options ``add_bus_arguments`` parsed into ``args``."""
    config: dict[str, Any] = dict(kw)
    for name in BUS_ARGUMENTS:
        attribute = f"{prefix}_{name}" if prefix else name
        if hasattr(args, attribute):
            value = getattr(args, attribute)
            if name == "bus_kwargs":
                config.update(value)
            else:
                config[name] = value
    return open_bus(context, **config)
