"""The MAVLink parameter protocol over the emulator's parameter table.

PARAM_REQUEST_LIST -> every PARAM_VALUE in index order; PARAM_REQUEST_READ by name (index -1)
or by index; PARAM_SET -> the value set, answered with PARAM_VALUE. A set out of bounds or of
the wrong type is refused by answering with the unchanged value (the protocol's way to say
no); unknown names get no answer (the sender times out), as in PX4.
"""

from __future__ import annotations

from collections.abc import Mapping

from pymavlink.dialects.v20 import common as mav

from sim.autopilot.params import PARAM_BY_NAME, PARAMS, decode_param, encode_param, in_bounds

INDEX_OF = {p.name: i for i, p in enumerate(PARAMS)}


def _param_id(raw: bytes | str) -> str:
    text = raw.decode(errors="replace") if isinstance(raw, bytes) else raw
    return text.split("\x00", 1)[0]


class ParamServer:
    """Holds current values (engineering units, ints as floats) and answers the protocol."""

    def __init__(self, values: Mapping[str, float]) -> None:
        unknown = set(values) - set(PARAM_BY_NAME)
        if unknown:
            raise KeyError(f"unknown parameters {sorted(unknown)}")
        self.values = dict(values)
        self.refused_sets = 0

    def value_message(self, name: str) -> mav.MAVLink_message:
        spec = PARAM_BY_NAME[name]
        return mav.MAVLink_param_value_message(
            name.encode(),
            encode_param(spec, self.values[name]),
            spec.mav_type,
            len(PARAMS),
            INDEX_OF[name],
        )

    def handle(self, msg: mav.MAVLink_message, system_id: int) -> list[mav.MAVLink_message]:
        kind = msg.get_type()
        if getattr(msg, "target_system", 0) not in (0, system_id):
            return []
        if kind == "PARAM_REQUEST_LIST":
            return [self.value_message(p.name) for p in PARAMS]
        if kind == "PARAM_REQUEST_READ":
            if msg.param_index >= 0:
                if msg.param_index >= len(PARAMS):
                    return []
                return [self.value_message(PARAMS[msg.param_index].name)]
            name = _param_id(msg.param_id)
            return [self.value_message(name)] if name in PARAM_BY_NAME else []
        if kind == "PARAM_SET":
            name = _param_id(msg.param_id)
            if name not in PARAM_BY_NAME:
                return []
            spec = PARAM_BY_NAME[name]
            value = decode_param(spec, msg.param_value)
            if msg.param_type == spec.mav_type and in_bounds(spec, value):
                self.values[name] = value
            else:
                self.refused_sets += 1
            return [self.value_message(name)]
        return []
