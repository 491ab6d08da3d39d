"""Pure estimation shared by central and the agents (issue 12): the constant-velocity Kalman
filter of a moving target. Imports only numpy, scipy and filterpy; never agent, central or sim."""
