"""Multi-target tracking on the vehicles' sightings: a constant-velocity Kalman filter per target."""
