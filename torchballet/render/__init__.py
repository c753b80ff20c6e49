"""Drawing only: the synthetic dancer video, overlays, and writing video files.

Reading video lives in :mod:`torchballet.data.video`.
"""

from torchballet.render.backgrounds import render_background
from torchballet.render.io import write_video
from torchballet.render.overlay import draw_overlay, limb_outlines, side_by_side, top_view
from torchballet.render.styles import STYLES, Material, RenderStyle, get_style
from torchballet.render.video import render_video

__all__ = [
    "render_video",
    "render_background",
    "RenderStyle",
    "Material",
    "STYLES",
    "get_style",
    "write_video",
    "draw_overlay",
    "top_view",
    "side_by_side",
    "limb_outlines",
]
