"""The session's recording: the Rerun logger, the 3D body, the viewer, its layout, the disk and memory it uses."""
