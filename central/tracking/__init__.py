"""Multi-target tracking on the sightings: a constant-velocity Kalman filter per target."""
