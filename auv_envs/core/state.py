"""Index layout of the batched vehicle state array.

The simulator holds one float64 array shaped ``(num_envs, n_vehicles, STATE_DIM)``; the last axis
is laid out as below (see ``docs/conventions.md`` for frames and signs).
"""

from __future__ import annotations

X = 0  #: east position (m)
Y = 1  #: north position (m)
Z = 2  #: depth, positive down (m)
PSI = 3  #: yaw angle psi_B, counter-clockwise from +x (rad)
U = 4  #: surge velocity relative to the water, body frame (m/s)
V = 5  #: sway velocity relative to the water, body frame (m/s), positive to port (left)
R = 6  #: yaw rate (rad/s)
W = 7  #: heave velocity, positive down (m/s)
S = 8  #: virtual-target arc length along the vehicle's own path (m)

VEHICLE_DIM = 8  #: number of physical vehicle states (everything but S)
STATE_DIM = 9  #: vehicle states plus the virtual target

NAMES = ("x", "y", "z", "psi", "u", "v", "r", "w", "s")
