"""A PX4-compatible autopilot per simulated vehicle, spoken to over real MAVLink.

`core.Px4Autopilot` is the protocol state machine (stepped with `now_s`, no I/O);
`udp.Px4UdpEndpoint` carries it over UDP on PX4 SITL's ports; `vehicle` holds the small
contract of the vehicle it flies and a kinematic stand-in.
"""
