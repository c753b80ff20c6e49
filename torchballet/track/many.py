"""Moved to :mod:`torchballet.commands.many`; this name is kept for one transition.

``track_many`` runs the ``track`` command's own steps for every video (the image
likelihood, the output files, the overlay), so it lives with the commands and
``torchballet.track`` imports neither the likelihood nor the renderer. Every name is
looked up in :mod:`torchballet.commands.many` on first use: importing this module
imports nothing of the commands.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # for type checkers only: at run time the names come from __getattr__
    from torchballet.commands.many import (
        MARKER_SUFFIX,
        SUMMARY_FILE,
        TrackOptions,
        VideoOutcome,
        init_sidecar,
        output_names,
        track_many,
    )

__all__ = [
    "TrackOptions",
    "VideoOutcome",
    "track_many",
    "output_names",
    "init_sidecar",
    "MARKER_SUFFIX",
    "SUMMARY_FILE",
]


def __getattr__(name: str) -> Any:
    """Any name of :mod:`torchballet.commands.many`, imported on first use."""
    if name.startswith("__"):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module("torchballet.commands.many"), name)
