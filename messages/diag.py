"""Per-process diagnostics: what each process received and rejected, served by a queryable."""

from __future__ import annotations

import msgspec

from messages.header import Header


class Diagnostics(msgspec.Struct, frozen=True, kw_only=True):
    """Counters of one process.

    received: key expression -> samples decoded and accepted.
    rejected: key expression -> samples dropped (undecodable, wrong type, wrong schema version,
        or refused by messages/admission.py or the node: a value out of bounds, a replay...).
    rejected_reasons: key expression -> reason (messages/admission.py Reason) -> samples.
    published: key expression -> samples this process put (what a recorder of the whole bus
        must hold: tests/integration/test_record.py counts an MCAP against it).
    """

    header: Header
    role: str
    process_id: str
    pid: int
    received: dict[str, int]
    rejected: dict[str, int]
    rejected_reasons: dict[str, dict[str, int]] = {}
    published: dict[str, int] = {}
