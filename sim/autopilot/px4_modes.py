"""PX4's flight modes as the emulator reports and accepts them.

PX4 packs its mode in HEARTBEAT.custom_mode as a little-endian union
{uint16 reserved; uint8 main_mode; uint8 sub_mode}, i.e. main << 16 | sub << 24
(src/modules/commander/px4_custom_mode.h).
"""

from __future__ import annotations

from enum import Enum, IntEnum


class Px4MainMode(IntEnum):
    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class Px4AutoSubMode(IntEnum):
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


class NavState(Enum):
    """The modes this emulator flies: (main mode, sub mode)."""

    MANUAL = (Px4MainMode.MANUAL, 0)
    POSCTL = (Px4MainMode.POSCTL, 0)
    TAKEOFF = (Px4MainMode.AUTO, Px4AutoSubMode.TAKEOFF)
    LOITER = (Px4MainMode.AUTO, Px4AutoSubMode.LOITER)
    LAND = (Px4MainMode.AUTO, Px4AutoSubMode.LAND)
    RTL = (Px4MainMode.AUTO, Px4AutoSubMode.RTL)
    OFFBOARD = (Px4MainMode.OFFBOARD, 0)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (int(main) << 16) | (int(sub) << 24)


def nav_state_of(main_mode: int, sub_mode: int) -> NavState | None:
    """The mode asked for by (main, sub), or None if this emulator does not fly it. A bare AUTO
    (sub 0) means LOITER, as PX4 does."""
    if main_mode == Px4MainMode.AUTO and sub_mode == 0:
        return NavState.LOITER
    for state in NavState:
        main, sub = state.value
        if main == main_mode and (sub == sub_mode or main != Px4MainMode.AUTO):
            return state
    return None


def nav_state_of_custom_mode(custom_mode: int) -> NavState | None:
    return nav_state_of((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)
