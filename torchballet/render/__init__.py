"""Synthetic dancer video, video files, and overlays."""

from torchballet.render.io import iter_frames, read_video, write_video
from torchballet.render.overlay import draw_overlay, limb_outlines, side_by_side, top_view
from torchballet.render.video import STYLES, RenderStyle, render_background, render_video

__all__ = [
    "render_video",
    "render_background",
    "RenderStyle",
    "STYLES",
    "write_video",
    "read_video",
    "iter_frames",
    "draw_overlay",
    "top_view",
    "side_by_side",
    "limb_outlines",
]
