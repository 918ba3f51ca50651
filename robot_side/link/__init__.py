"""The daemon's link to the teleop side: wire schemas, Zenoh transport, correction intake, lease, stop signals."""
