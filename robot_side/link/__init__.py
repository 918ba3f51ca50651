"""The daemon's link to the teleop side: wire schemas, transport, intake, lease, stop signals, state broadcast."""
