"""argparse types for the command line's numbers and endpoints: each says why it refuses.

argparse turns the ArgumentTypeError into `error: argument --x: REASON` and exit code 2, so
a bad number is refused before anything connects or starts.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable

from messages.keys import Keys

# <protocol>/<address>[?metadata][#config], as Zenoh spells endpoints (tcp/127.0.0.1:7447)
_IP_TRANSPORTS = ("tcp", "udp", "tls", "quic", "ws")
_ENDPOINT = re.compile(r"^[a-z][a-z0-9+-]*/[^/?#\s][^\s]*$")
MAX_SEED = 2**63 - 1  # the seeds numpy's default_rng and msgspec ints both take
MAX_PORT = 65535


def number(
    kind: type[int] | type[float],
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
) -> Callable[[str], float]:
    """A type function: `kind(text)` within [low, high] (low excluded when low_open)."""

    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {_article(kind)}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        if low is not None and (value <= low if low_open else value < low):
            sign = ">" if low_open else ">="
            raise argparse.ArgumentTypeError(f"{text} is out of range: it must be {sign} {low:g}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"{text} is out of range: it must be <= {high:g}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its messages
    return parse


def _article(kind: type) -> str:
    return "an integer" if kind is int else "a number"


positive_float = number(float, 0.0, low_open=True)
non_negative_float = number(float, 0.0)
fraction = number(float, 0.0, 1.0)
positive_int = number(int, 1)
seed = number(int, 0, MAX_SEED)
port = number(int, 1, MAX_PORT)


def endpoint(text: str) -> str:
    """A Zenoh endpoint `<protocol>/<address>`, like tcp/127.0.0.1:7447; on an IP transport
    (tcp, udp, tls, quic, ws) the address ends in a port, 1-65535."""
    if not _ENDPOINT.match(text):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a Zenoh endpoint: write <protocol>/<address>, like tcp/127.0.0.1:7447"
        )
    protocol, address = text.split("/", 1)
    if protocol in _IP_TRANSPORTS:
        port_text = address.split("#", 1)[0].rsplit(":", 1)
        if len(port_text) != 2 or not port_text[1].isdigit() or not 1 <= int(port_text[1]) <= 65535:
            raise argparse.ArgumentTypeError(
                f"{text!r} names no port: write {protocol}/<host>:<port>, like "
                f"{protocol}/127.0.0.1:7447"
            )
    return text


def fleet(text: str) -> str:
    """A fleet name that can be a key expression's chunk (messages.keys.Keys says which)."""
    try:
        Keys(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text
