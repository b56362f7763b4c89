"""``lenssim dolly``: a dolly-zoom sequence (camera distance and focal length tied)."""

from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser("dolly", help="dolly-zoom sequence (frames + GIF)")
    p.set_defaults(func=lambda args: 0)
