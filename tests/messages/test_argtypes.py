"""Every command-line number and endpoint is range-checked by argparse: exit code 2 and a
message that says why, before anything connects, starts or reads a file."""

from __future__ import annotations

import argparse
from collections.abc import Callable

import pytest

from agent.plan_cli import main as plan_main
from central.assign_cli import main as assign_main
from central.fault_cli import main as fault_main
from central.mode_cli import main as mode_main
from central.status import main as status_main
from messages.argtypes import endpoint, number
from sim.launcher import main as up_main
from sim.process import main as sim_main

Main = Callable[[list[str]], int]
FAULT = ["inject", "wheel_radius", "--vehicle", "1"]
CASES: list[tuple[str, Main, list[str], str]] = [
    ("up --seed", up_main, ["--seed", "-1"], "--seed: -1 is out of range: it must be >= 0"),
    ("up --port", up_main, ["--port", "-1"], "--port: -1 is out of range: it must be >= 1"),
    ("up --port high", up_main, ["--port", "70000"], "it must be <= 65535"),
    ("up --vehicles", up_main, ["--vehicles", "0"], "argument --vehicles: 0 is out of range"),
    ("up --wall-timeout-s", up_main, ["--wall-timeout-s", "0"], "it must be > 0"),
    ("sim --seed", sim_main, ["s.toml", "--seed", "x"], "argument --seed: 'x' is not an integer"),
    ("status --timeout-s", status_main, ["--timeout-s", "-2"], "argument --timeout-s: -2 is out"),
    ("connect timeout", status_main, ["--connect-timeout-s", "-1"], "it must be > 0"),
    ("connect timeout nan", mode_main, ["auto", "--connect-timeout-s", "nan"], "not a finite"),
    ("fleet", status_main, ["--fleet", "a/b"], "argument --fleet: fleet name 'a/b' must be"),
    ("up fleet", up_main, ["--fleet", "*"], "argument --fleet: fleet name '*' must be"),
    ("connect garbage", status_main, ["--connect", "garbage"], "'garbage' is not a Zenoh endpoint"),
    ("fault --vehicle", fault_main, ["inject", "kidnap", "--vehicle", "0"], "--vehicle: 0 is out"),
    ("fault --scale", fault_main, [*FAULT, "--scale", "-1"], "argument --scale: -1 is out"),
    ("fault --drop", fault_main, [*FAULT, "--drop", "1.5"], "it must be <= 1"),
    ("fault --delay", fault_main, [*FAULT, "--delay", "11"], "it must be <= 10"),
    ("fault --in", fault_main, [*FAULT, "--in", "-3"], "argument --in: -3 is out of range"),
    ("fault --dx", fault_main, [*FAULT, "--dx", "inf"], "'inf' is not a finite number"),
    ("plan --limit", plan_main, ["--map", "m", "--limit", "-5"], "argument --limit: -5 is out"),
    ("plan --bucket", plan_main, ["--map", "m", "--bucket", "-2"], "it must be >= -1"),
    ("assign --time-limit", assign_main, ["p.json", "--time-limit", "0"], "it must be > 0"),
    ("assign --seed", assign_main, ["p.json", "--seed", "-1"], "it must be >= 0"),
]


@pytest.mark.parametrize(
    ("main", "argv", "words"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_out_of_range_numbers_exit_2_and_say_why(
    main: Main, argv: list[str], words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as stopped:
        main(argv)
    assert stopped.value.code == 2
    assert words in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "value"), [("0", 0), ("7", 7), ("9223372036854775807", 2**63 - 1)]
)
def test_in_range_numbers_pass_unchanged(text: str, value: int) -> None:
    assert number(int, 0, 2**63 - 1)(text) == value


def test_endpoints_need_a_protocol_and_an_address() -> None:
    assert endpoint("tcp/127.0.0.1:7447") == "tcp/127.0.0.1:7447"
    assert endpoint("udp/[::1]:7447") == "udp/[::1]:7447"
    for bad in ("127.0.0.1:7447", "tcp/", "/x", "tcp 127.0.0.1"):
        with pytest.raises(argparse.ArgumentTypeError, match="not a Zenoh endpoint"):
            endpoint(bad)


def test_an_ip_endpoint_needs_a_port_in_range() -> None:
    assert endpoint("tls/fleet.example:7447") == "tls/fleet.example:7447"
    for bad in ("tcp/127.0.0.1", "tcp/127.0.0.1:0", "tcp/127.0.0.1:65536", "udp/[::1]:x"):
        with pytest.raises(argparse.ArgumentTypeError, match="names no port"):
            endpoint(bad)
