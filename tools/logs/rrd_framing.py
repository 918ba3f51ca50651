"""The byte layout of a Rerun ``.rrd`` file, as this project reads it: a file header, then messages
each with a 16-byte header (kind, length), the last one (End) followed by a fixed-size footer.

Shared by the reader (``tools.logs.reader``), which walks the messages, and the probe
(``tools.logs.rrd_probe``), which decodes them one at a time; neither imports the other's module.
"""

from __future__ import annotations

FOURCC = b"RRF2"
FILE_HEADER_BYTES = 12
MESSAGE_HEADER_BYTES = 16
FILE_FOOTER_BYTES = 32
# Message kinds of the RRD framing (re_log_encoding): End carries the footer/manifest.
KIND_END, KIND_STORE_INFO, KIND_ARROW, KIND_BLUEPRINT_ACTIVATION = 0, 1, 2, 3
KNOWN_KINDS = (KIND_END, KIND_STORE_INFO, KIND_ARROW, KIND_BLUEPRINT_ACTIVATION)


def rebuilt_rrd(data: bytes, messages: list[tuple[int, int, int]]) -> bytes:
    """An .rrd's bytes made of ``data``'s file header and just ``messages`` (with their headers), in that order."""
    out = bytearray(data[:FILE_HEADER_BYTES])
    for _, start, end in messages:
        out += data[start - MESSAGE_HEADER_BYTES:end]
    return bytes(out)
