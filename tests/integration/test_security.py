"""TLS with mutual authentication and the router's access control, on a real router process.

The router is `swarm router` (the embedded Python router) with the configuration of a keys
folder made by messages/security.py; clients are Zenoh sessions of this test. What may pass
is judged by an oracle written from the rules of issue 11, not from the topic table: an agent
publishes only its own vehicle's keys, only central commands vehicles, only the operator
commands central (and injects faults), the sim alone publishes the clock, the sensors, the
camera and the truth.
"""

from __future__ import annotations

import datetime
import json
import sys
import time
from collections import defaultdict
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh
from cryptography import x509
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric import ec

from messages.security import KeysFolder, client_tls, init_keys, make_ca, make_leaf
from messages.transport import client_config
from sim.launcher import free_port, wait_for_port
from tests.integration.conftest import Processes, wait_until

FLEET = "sec"
VEHICLES = (1, 2)
ROOT = f"zs/{FLEET}"
SETTLE_S = 0.6  # declarations reach the router and back over loopback in ms; a wide margin
OPEN_TIMEOUT_S = 1.0


@dataclass
class Router:
    endpoint: str
    folder: KeysFolder
    tmp: Path


@pytest.fixture(scope="module")
def router(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Router]:
    tmp = tmp_path_factory.mktemp("secure")
    folder, _ = init_keys(tmp / "keys", FLEET, VEHICLES)
    port = free_port()
    endpoint = f"tls/127.0.0.1:{port}"
    procs = Processes(tmp)
    try:
        procs.start(
            "router", "-m", "central.router", "--listen", endpoint, "--fleet", FLEET,
            "--config", str(folder.config("router")),
        )
        assert wait_for_port(port, 20.0), procs.log("router")
        yield Router(endpoint, folder, tmp)
    finally:
        procs.cleanup()


def open_as(router: Router, config: Path | str) -> zenoh.Session:
    return zenoh.open(client_config([router.endpoint], str(config), OPEN_TIMEOUT_S))


def write_config(path: Path, tls: Mapping[str, object]) -> Path:
    path.write_text(json.dumps({"transport": {"link": {"tls": tls}}}))
    return path


def bad_credentials(router: Router) -> dict[str, Path]:
    """Client configurations that must not open a session: no certificate, one from another
    CA, an expired one from the right CA, and the right certificate with a foreign CA."""
    tmp, folder = router.tmp, router.folder
    now = datetime.datetime.now(datetime.UTC)
    other_key, other_ca = make_ca("another fleet", now)
    bad: dict[str, Path] = {}
    only_ca = {"root_ca_certificate": str(folder.ca)}
    bad["no certificate"] = write_config(tmp / "none.json5", only_ca)
    cn = f"agent-1.{FLEET}"  # the right name, the wrong signer
    for name, (key, cert) in {
        "another CA": make_leaf(other_key, other_ca, cn, now, now + datetime.timedelta(days=1)),
        "expired": _leaf_of(folder, cn, now - datetime.timedelta(days=10),
                            now - datetime.timedelta(days=1)),
    }.items():
        stem = name.replace(" ", "_")
        (tmp / f"{stem}.key").write_bytes(key.private_bytes(
            serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption()))
        (tmp / f"{stem}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        bad[name] = write_config(tmp / f"{stem}.json5", {
            "root_ca_certificate": str(folder.ca),
            "connect_private_key": str(tmp / f"{stem}.key"),
            "connect_certificate": str(tmp / f"{stem}.pem"),
            "enable_mtls": True,
        })
    (tmp / "other_ca.pem").write_bytes(other_ca.public_bytes(serialization.Encoding.PEM))
    tls = client_tls(folder, "agent-1")["transport"]["link"]["tls"]
    bad["router of another CA"] = write_config(
        tmp / "foreign_root.json5", tls | {"root_ca_certificate": str(tmp / "other_ca.pem")}
    )
    return bad


def _leaf_of(
    folder: KeysFolder, cn: str, not_before: datetime.datetime, not_after: datetime.datetime
) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A certificate signed by the fleet's own CA, valid [not_before, not_after]."""
    ca_cert = x509.load_pem_x509_certificate(folder.ca.read_bytes())
    ca_key = serialization.load_pem_private_key((folder.path / "ca.key").read_bytes(), None)
    assert isinstance(ca_key, ec.EllipticCurvePrivateKey)
    return make_leaf(ca_key, ca_cert, cn, not_before, not_after)


def test_bad_credentials_open_no_session_and_move_no_sample(router: Router) -> None:
    seen: list[str] = []
    with open_as(router, router.folder.config("central")) as central:
        central.declare_subscriber(
            f"{ROOT}/vehicle/*/state", lambda s: seen.append(str(s.key_expr))
        )
        with open_as(router, router.folder.config("agent-1")) as good:
            time.sleep(SETTLE_S)
            good.put(f"{ROOT}/vehicle/1/state", b"control")
            opened = []
            for name, config in bad_credentials(router).items():
                try:
                    session = open_as(router, config)
                except zenoh.ZError:
                    continue
                opened.append(name)  # should never happen: prove it moves nothing either way
                received: list[str] = []

                def on_bad(sample: zenoh.Sample, got: list[str] = received) -> None:
                    got.append(str(sample.key_expr))

                session.declare_subscriber(f"{ROOT}/vehicle/1/intent", on_bad)
                session.put(f"{ROOT}/vehicle/2/state", b"bad")
                time.sleep(SETTLE_S)
                good.put(f"{ROOT}/vehicle/1/intent", b"for the bad client")
                time.sleep(SETTLE_S)
                session.close()
                assert received == [], name
            time.sleep(SETTLE_S)
    assert opened == []
    assert seen == [f"{ROOT}/vehicle/1/state"]  # the control sample, and nothing else


# -- the access-control matrix ----------------------------------------------------------------

IDENTITIES = ("sim", "central", "operator", "agent-1", "agent-2")
PUBSUB_KEYS = (
    "clock", "camera/fixes", "sim/truth", "sim/faults",
    *(f"sim/{v}/sensors" for v in VEHICLES), *(f"sim/{v}/actuation" for v in VEHICLES),
    *(f"vehicle/{v}/{what}" for v in VEHICLES
      for what in ("state", "bid", "intent", "health", "path", "command", "manual")),
    "central/bid_request", "central/assignment", "central/command", "central/targets",
    "central/targets/remove", "central/orders", "central/fence", "central/geofence",
)


def may_publish(identity: str, key: str) -> bool:
    """The rules of issue 11, written out independently of messages/topics.py."""
    parts = key.split("/")
    if parts[0] == "vehicle":
        if parts[2] == "command":
            return identity == "central"  # only central commands vehicles
        if parts[2] == "manual":
            return identity == "operator"  # only the operator drives one by hand
        return identity == f"agent-{parts[1]}"  # an agent publishes only its own keys
    if parts[0] == "sim" and parts[-1] == "actuation":
        return identity == f"agent-{parts[1]}"
    if key in ("clock", "camera/fixes", "sim/truth") or parts[-1] == "sensors":
        return identity == "sim"  # the sim alone publishes the world
    if key in ("central/bid_request", "central/assignment", "central/geofence"):
        return identity == "central"
    return identity == "operator"  # central/{command,targets,orders,fence}, sim/faults


def reader_of(key: str) -> str:
    """An identity that is meant to read `key` (it is the witness of what gets through)."""
    parts = key.split("/")
    if parts[0] == "vehicle" and parts[2] in ("command", "intent", "manual"):
        return f"agent-{3 - int(parts[1])}" if parts[2] == "intent" else f"agent-{parts[1]}"
    if parts[-1] == "sensors":
        return f"agent-{parts[1]}"
    if parts[-1] == "actuation" or key == "sim/faults":
        return "sim"
    if key in ("central/bid_request", "camera/fixes", "clock", "central/geofence"):
        return "agent-1"
    if key in ("sim/truth", "central/assignment") or parts[-1] == "path":
        return "operator"
    return "central"


def test_every_identity_on_every_key_only_the_allowed_get_through(router: Router) -> None:
    folder = router.folder
    received: dict[str, set[tuple[str, str]]] = defaultdict(set)
    snooped: dict[str, list[str]] = defaultdict(list)
    readers = {who: open_as(router, folder.config(who)) for who in IDENTITIES}
    writers = {who: open_as(router, folder.config(who)) for who in IDENTITIES}
    try:
        for key in PUBSUB_KEYS:
            def on_sample(sample: zenoh.Sample, key: str = key) -> None:
                received[key].add((sample.payload.to_bytes().decode(), str(sample.key_expr)))

            readers[reader_of(key)].declare_subscriber(f"{ROOT}/{key}", on_sample)
        for who, pattern in (  # reads that are denied: they must get nothing of these keys
            ("agent-1", f"{ROOT}/**"),
            ("agent-1", f"{ROOT}/vehicle/2/command"),
            ("agent-1", f"{ROOT}/sim/truth"),
            ("agent-2", f"{ROOT}/sim/1/sensors"),
            ("sim", f"{ROOT}/central/orders"),
        ):
            def on_snoop(sample: zenoh.Sample, who: str = who) -> None:
                snooped[who].append(str(sample.key_expr))

            readers[who].declare_subscriber(pattern, on_snoop)
        time.sleep(SETTLE_S)
        publishers = {  # as the shell publishes: a declared publisher per key
            (who, key): session.declare_publisher(f"{ROOT}/{key}")
            for who, session in writers.items()
            for key in PUBSUB_KEYS
        }
        time.sleep(SETTLE_S)
        for (who, key), publisher in publishers.items():
            publisher.put(f"{who}|declared".encode())
            writers[who].put(f"{ROOT}/{key}", f"{who}|raw".encode())  # as a forger would
        time.sleep(2 * SETTLE_S)
    finally:
        for session in [*readers.values(), *writers.values()]:
            session.close()
    denied_delivered = []
    allowed_missing = []
    for key in PUBSUB_KEYS:
        got = {sender for sender, _ in received[key]}
        allowed = {
            f"{who}|{how}"
            for who in IDENTITIES
            if may_publish(who, key)
            for how in ("declared", "raw")
        }
        denied_delivered += [(who, key) for who in got - allowed]
        allowed_missing += [(who, key) for who in allowed - got]
    assert denied_delivered == []
    assert allowed_missing == []  # the test can fail: the allowed samples do arrive
    forbidden = {"agent-1": ("/vehicle/2/command", "/sim/truth", "/sim/2/sensors",
                             "/central/orders", "/vehicle/2/state"),
                 "agent-2": ("/sim/1/sensors",), "sim": ("/central/orders",)}
    for who, keys in snooped.items():
        assert [k for k in keys if k.endswith(forbidden.get(who, ()))] == [], who
    assert sum(len(v) for v in received.values()) == 2 * sum(
        1 for key in PUBSUB_KEYS for who in IDENTITIES if may_publish(who, key)
    )


def test_liveliness_and_queryables_only_from_their_owners(router: Router) -> None:
    folder = router.folder
    tokens: set[str] = set()
    with (
        open_as(router, folder.config("operator")) as operator,
        open_as(router, folder.config("agent-1")) as agent1,
        open_as(router, folder.config("agent-2")) as agent2,
        open_as(router, folder.config("central")) as central,
    ):
        operator.liveliness().declare_subscriber(
            f"{ROOT}/alive/*/*", lambda s: tokens.add(str(s.key_expr)), history=True
        )
        # the router's own token, from the subscriber's history: the subscriber is in place at
        # the router. Tokens declared before that, within a millisecond of the subscriber,
        # could fall between its history and its live part (agent 1's, once in make test)
        wait_until(lambda: f"{ROOT}/alive/router/0" in tokens, 10.0, "the router's token")
        agent1.liveliness().declare_token(f"{ROOT}/alive/agent/1")  # its own: allowed
        agent1.liveliness().declare_token(f"{ROOT}/alive/agent/2")  # a phantom vehicle
        agent1.liveliness().declare_token(f"{ROOT}/alive/central/0")  # a fake central
        agent1.declare_queryable(f"{ROOT}/central/status", lambda q: q.reply(q.key_expr, b"fake"))
        legit = {f"{ROOT}/alive/agent/1", f"{ROOT}/alive/router/0"}
        try:
            wait_until(lambda: legit <= tokens, 10.0, "the allowed tokens")
        except pytest.fail.Exception:
            pytest.fail(f"not all of {sorted(legit)} came within 10 s; seen: {sorted(tokens)}")
        time.sleep(SETTLE_S)  # the denied ones had as long, and more
        before_central = set(tokens)
        fake = [r for r in operator.get(f"{ROOT}/central/status", timeout=1.0) if r.ok]
        central.declare_queryable(f"{ROOT}/central/status", lambda q: q.reply(q.key_expr, b"real"))
        central.liveliness().declare_token(f"{ROOT}/alive/central/0")

        def status_replies(session: zenoh.Session) -> list[bytes]:
            replies = session.get(f"{ROOT}/central/status", timeout=1.0)
            return [r.ok.payload.to_bytes() for r in replies if r.ok]

        real = wait_until(lambda: status_replies(operator), 10.0, "central's real status")
        stolen = status_replies(agent2)
        wait_until(lambda: f"{ROOT}/alive/central/0" in tokens, 10.0, "central's token")
    assert fake == []
    assert real == [b"real"]  # the real central answers the operator
    assert stolen == []  # an agent may not query central's status
    assert before_central == {f"{ROOT}/alive/agent/1", f"{ROOT}/alive/router/0"}
    assert tokens == before_central | {f"{ROOT}/alive/central/0"}  # the real one is seen


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
