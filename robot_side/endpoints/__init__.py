"""Robot endpoints behind one protocol: the table of ``--endpoint`` URLs, the conformance checker, NAOqi, LoLA, the stand-in."""
