"""Which telemetry streams are due, at the rates a peer asked for (MAV_CMD_SET_MESSAGE_INTERVAL).

Interval semantics from the MAVLink spec: param2 in microseconds; -1 disables the stream,
0 restores its default. Streams we do not have are UNSUPPORTED; a NaN interval is DENIED.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

# Stream -> default interval (s).
DEFAULT_INTERVALS_S = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.05,
    mav.MAVLINK_MSG_ID_ATTITUDE: 0.05,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.5,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 2.0,
}
SLACK_S = 1e-6  # a stream due at k * interval is not skipped by float rounding


class StreamScheduler:
    def __init__(self) -> None:
        self.intervals_s = dict(DEFAULT_INTERVALS_S)
        self._last_emit_s: dict[int, float] = {}

    def set_interval(self, msg_id: int, interval_us: float) -> int:
        """A MAV_RESULT for MAV_CMD_SET_MESSAGE_INTERVAL(msg_id, interval_us)."""
        if msg_id not in DEFAULT_INTERVALS_S or msg_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return mav.MAV_RESULT_UNSUPPORTED
        if not math.isfinite(interval_us):
            return mav.MAV_RESULT_DENIED
        if interval_us == 0:
            self.intervals_s[msg_id] = DEFAULT_INTERVALS_S[msg_id]
        else:
            self.intervals_s[msg_id] = math.inf if interval_us < 0 else interval_us * 1e-6
        return mav.MAV_RESULT_ACCEPTED

    def due(self, now_s: float) -> list[int]:
        return [
            msg_id
            for msg_id, interval_s in self.intervals_s.items()
            if now_s - self._last_emit_s.get(msg_id, -math.inf) >= interval_s - SLACK_S
        ]

    def sent(self, msg_id: int, now_s: float) -> None:
        self._last_emit_s[msg_id] = now_s
