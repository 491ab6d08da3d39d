"""The vehicle side of an agent: one seam, `VehicleLink`, with a sim and (later) a MAVLink side."""
