"""Virtual-spring matching of image line segments to model lines (seed paper, section 3.2).

A model line (a cylinder's silhouette line) is pulled towards an image segment by two
virtual springs, one at each segment end, whose other end slides freely on the model
line: their extensions are the perpendicular distances ``p1, p2`` of the segment ends
to the (infinite) model line, and the spring force is ``F = F1 + F2 = |p1| + |p2|``
(pixels, unit stiffness). A segment counts only where its projection onto the model
line overlaps the line's extent, weighted by orientation agreement ``cos^(2k)`` of the
angle between the two, and with an exponential decay ``exp(-F / sigma)`` so far
segments count little. The support of a model line is::

    support = sum_s  w_s * overlap_s / (length + 1) * cos_s^(2k) * exp(-F_s / sigma)

(``overlap_s``: pixels of the model line covered by segment ``s``'s projection,
``w_s``: a per-segment weight, e.g. 0 for padding). A segment lying on the line has
``F = 0`` and covers it: support 1. The edge log-likelihood of a line is
``log(eps + support)``, a soft minimum of the spring force with ``-sigma log eps``
playing the force of an unexplained line.

Fast path (:func:`line_log_support`): the segments are first pruned, per video, to those
whose bounding box meets the particle cloud's bounding box dilated by
``prune_sigmas * sigma`` (any dropped segment has ``F > prune_sigmas * sigma``, so a
contribution below ``exp(-prune_sigmas)``), and all the projections of segment ends on
the lines' normal and direction come from one batched matrix product, which also gives
the orientation agreement for free (``cos = (t2 - t1) / segment length``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch

from torchballet._checks import check_shape
from torchballet.errors import ConfigError

__all__ = [
    "SpringForce",
    "spring_force",
    "spring_support",
    "line_log_support",
    "grouped_log_support",
    "explained_by_lines",
]

_EPS_LEN2 = 1e-6


class SpringForce(NamedTuple):
    """Spring quantities of every (model line, segment) pair, shape :math:`(..., S)`.

    Attributes:
        force: ``F1 + F2``, the perpendicular distances of the two segment ends to
            the model line, pixels.
        overlap: length in pixels of the model line's extent covered by the
            segment's projection onto it (0 when they do not overlap).
        orientation: ``cos^2`` of the angle between segment and model line.
        line_length: the model line's length broadcast to :math:`(..., 1)`.
        segment_length: the segments' lengths, :math:`(..., S)`.
    """

    force: torch.Tensor
    overlap: torch.Tensor
    orientation: torch.Tensor
    line_length: torch.Tensor
    segment_length: torch.Tensor


def _line_frame(
    lines: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Start ``a``, unit direction ``d``, unit normal ``n``, length of lines ``(..., 2, 2)``."""
    a = lines[..., 0, :]
    vec = lines[..., 1, :] - a
    length = torch.sqrt((vec * vec).sum(-1) + _EPS_LEN2)
    d = vec / length.unsqueeze(-1)
    n = torch.stack([-d[..., 1], d[..., 0]], dim=-1)
    return a, d, n, length


def spring_force(model_lines: torch.Tensor, segments: torch.Tensor) -> SpringForce:
    """Virtual-spring force between model lines and image segments, all pairs.

    The reference formulation; :func:`line_log_support` computes the same support
    faster for large batches.

    Args:
        model_lines: end points ``((u1, v1), (u2, v2))`` with shape :math:`(..., 2, 2)`.
        segments: ``(x1, y1, x2, y2)`` with shape :math:`(..., S, 4)`, leading dims
            broadcastable against ``model_lines``'.

    Returns:
        the :class:`SpringForce` of every pair, fields of shape :math:`(..., S)`.

    Example:
        >>> line = torch.tensor([[0.0, 0.0], [10.0, 0.0]])
        >>> seg = torch.tensor([[2.0, 0.0, 8.0, 0.0], [0.0, 5.0, 10.0, 5.0]])
        >>> spring_force(line, seg).force
        tensor([ 0., 10.])
    """
    check_shape(model_lines, ("...", 2, 2), "model_lines")
    check_shape(segments, ("...", None, 4), "segments")
    a, d, n, length = _line_frame(model_lines)
    e = segments.reshape(*segments.shape[:-1], 2, 2)  # (..., S, end, uv)
    rel = e - a[..., None, None, :]
    p = (rel * n[..., None, None, :]).sum(-1)  # (..., S, 2) perpendicular
    t = (rel * d[..., None, None, :]).sum(-1)  # (..., S, 2) along
    seg_vec = e[..., 1, :] - e[..., 0, :]
    seg_len2 = (seg_vec * seg_vec).sum(-1)
    force = p.abs().sum(-1)
    orientation = (t[..., 1] - t[..., 0]).square() / (seg_len2 + _EPS_LEN2)
    lo = torch.minimum(t[..., 0], t[..., 1]).clamp(min=0.0)
    hi = torch.minimum(torch.maximum(t[..., 0], t[..., 1]), length.unsqueeze(-1))
    overlap = (hi - lo).clamp(min=0.0)
    return SpringForce(
        force=force,
        overlap=overlap,
        orientation=orientation,
        line_length=length.unsqueeze(-1),
        segment_length=torch.sqrt(seg_len2 + _EPS_LEN2),
    )


def spring_support(
    spring: SpringForce,
    *,
    sigma: float = 3.0,
    orientation_power: int = 2,
    weight: torch.Tensor | None = None,
) -> torch.Tensor:
    """Support of each model line by the segments: the sum in the module docstring.

    Args:
        spring: the pair quantities from :func:`spring_force`, fields :math:`(..., S)`.
        sigma: decay length of the spring force, pixels.
        orientation_power: ``k`` in ``cos^(2k)``.
        weight: per-segment weights broadcastable to :math:`(..., S)` (padding: 0).

    Returns:
        support with shape :math:`(...)`, 1 for a line exactly covered by one segment.
    """
    _check_params(sigma, orientation_power)
    score = (
        spring.overlap / (spring.line_length + 1.0)
        * spring.orientation.pow(orientation_power)
        * torch.exp(-spring.force / sigma)
    )
    if weight is not None:
        score = score * weight
    return score.sum(-1)


def _check_params(sigma: float, orientation_power: int) -> None:
    if not sigma > 0:
        raise ConfigError(f"spring decay sigma must be > 0 pixels, got {sigma}")
    if orientation_power < 0:
        raise ConfigError(f"orientation_power must be >= 0, got {orientation_power}")


def explained_by_lines(
    segments: torch.Tensor, lines: torch.Tensor, *, sigma: float = 3.0, orientation_power: int = 2
) -> torch.Tensor:
    """How much of each segment is explained by fixed lines (e.g. the torso outline).

    Args:
        segments: ``(x1, y1, x2, y2)`` with shape :math:`(B, S, 4)`.
        lines: fixed model lines with shape :math:`(M, 2, 2)`.
        sigma: spring decay length, pixels.
        orientation_power: ``k`` in ``cos^(2k)``.

    Returns:
        a value in ``[0, 1]`` per segment, shape :math:`(B, S)`: the fraction of the
        segment lying along one of the lines, decayed by its spring force.
    """
    _check_params(sigma, orientation_power)
    check_shape(segments, (None, None, 4), "segments")
    check_shape(lines, (None, 2, 2), "lines")
    sp = spring_force(lines[None], segments[:, None])  # fields (B, M, S)
    frac = sp.overlap / sp.segment_length
    score = frac * sp.orientation.pow(orientation_power) * torch.exp(-sp.force / sigma)
    return score.sum(dim=1).clamp(0.0, 1.0)


def line_log_support(
    lines: torch.Tensor,
    segments: torch.Tensor,
    weight: torch.Tensor,
    *,
    sigma: float = 3.0,
    orientation_power: int = 2,
    eps: float = 1e-2,
    prune_sigmas: float | None = 8.0,
) -> torch.Tensor:
    """Edge log-likelihood ``log(eps + support)`` of many model lines per video.

    Args:
        lines: model lines of video ``b`` with shape :math:`(B, N, 2, 2)` (e.g. the
            ``N = 2P`` boundary lines of one limb over all particles).
        segments: the video's segments ``(x1, y1, x2, y2)``, shape :math:`(B, S, 4)`.
        weight: per-segment weights with shape :math:`(B, S)` (0 for padding).
        sigma: spring decay length, pixels.
        orientation_power: ``k`` in ``cos^(2k)``.
        eps: support of a line with no segment near it (``log eps`` is the floor).
        prune_sigmas: drop segments farther than ``prune_sigmas * sigma`` from the
            lines' bounding box (exact up to ``exp(-prune_sigmas)`` per segment);
            ``None`` keeps all segments.

    Returns:
        log support with shape :math:`(B, N)`.
    """
    _check_params(sigma, orientation_power)
    if not eps > 0:
        raise ConfigError(f"eps must be > 0, got {eps}")
    check_shape(lines, (None, None, 2, 2), "lines")
    check_shape(segments, (lines.shape[0], None, 4), "segments")
    check_shape(weight, (lines.shape[0], segments.shape[1]), "weight")
    return grouped_log_support(
        lines[:, None], segments, weight, sigma=sigma, orientation_power=orientation_power,
        eps=eps, prune_sigmas=prune_sigmas,
    )[:, 0]


def grouped_log_support(
    lines: torch.Tensor,
    segments: torch.Tensor,
    weight: torch.Tensor,
    *,
    sigma: float = 3.0,
    orientation_power: int = 2,
    eps: float = 1e-2,
    prune_sigmas: float | None = 8.0,
    counts: list[int] | None = None,
) -> torch.Tensor:
    """:func:`line_log_support` of ``G`` groups of lines, each pruned on its own.

    The per-line frames and the pruning masks of all groups come from one pass; only
    the pair arithmetic runs per group (a short loop, e.g. over the four limbs), each
    on the segments near its own group, so no group is padded to another's count.
    Inputs are not checked (see :func:`line_log_support`).

    Args:
        lines: model lines with shape :math:`(B, G, N, 2, 2)`.
        segments: ``(x1, y1, x2, y2)`` with shape :math:`(B, S, 4)`.
        weight: per-segment weights with shape :math:`(B, S)`.
        sigma: spring decay length, pixels.
        orientation_power: ``k`` in ``cos^(2k)``.
        eps: support floor.
        prune_sigmas: pruning distance in units of ``sigma``; ``None`` keeps all.
        counts: without pruning, how many of the ``S`` segments are each video's own
            (the rest pad it to the batch's most); each video is then summed over its
            own, as alone. ``None``: all ``S``.

    Returns:
        log support with shape :math:`(B, G, N)`.
    """
    nb, ng, nl = lines.shape[:3]
    dtype = lines.dtype
    segments = segments.to(dtype)
    weight = weight.to(dtype)
    a, d, n, length = _line_frame(lines)  # (B, G, N, 2), ..., (B, G, N)
    # rows n_i / sigma, d_i: the perpendicular distances come out in units of sigma.
    frame = torch.cat([n * (1.0 / sigma), d], dim=-1).reshape(nb, ng, 2 * nl, 2)
    offset = (frame * a.repeat_interleave(2, dim=2)).sum(-1)  # (B, G, 2N)
    # cos^(2k) with cos = (t2 - t1) / |segment|: the 1/|segment|^(2k) and the segment
    # weight are per segment, folded into one factor.
    seg_vec = segments[..., 2:] - segments[..., :2]
    inv_len2 = 1.0 / ((seg_vec * seg_vec).sum(-1) + _EPS_LEN2)  # (B, S)
    per_segment = weight * inv_len2.pow(orientation_power)  # (B, S)
    near: torch.Tensor | None = None
    if prune_sigmas is not None:
        margin = prune_sigmas * sigma
        with torch.no_grad():
            pts = lines.detach().reshape(nb, ng, -1, 2)
            lo = (pts.amin(dim=2) - margin).unsqueeze(2)  # (B, G, 1, 2)
            hi = (pts.amax(dim=2) + margin).unsqueeze(2)
            s_lo = torch.minimum(segments[..., :2], segments[..., 2:]).unsqueeze(1)
            s_hi = torch.maximum(segments[..., :2], segments[..., 2:]).unsqueeze(1)
            near = ((s_hi >= lo) & (s_lo <= hi)).all(-1) & (weight > 0).unsqueeze(1)
            kept = near.sum(-1).T.tolist()  # (G, B) segments kept per group and video
            order = torch.argsort((~near).to(torch.int8), dim=2, stable=True)
    out = []
    # per group: the lines' frames, offsets and lengths, and (pruned) the segments'
    # factors with the pruning applied, as views made once
    frames, offsets, lengths = frame.unbind(1), offset.unbind(1), length.unbind(1)
    factors = None if near is None else (per_segment.unsqueeze(1) * near).unbind(1)
    for g in range(ng):  # a few groups (limbs); the particles stay batched
        seg_g, factor_g, per_video = segments, per_segment, counts
        if near is not None and factors is not None:
            count = max(kept[g])
            if count == 0:
                # No segment near any line: the floor, still attached to the graph.
                out.append(lines[:, g].sum(dim=(-1, -2)) * 0.0 + math.log(eps))
                continue
            idx = order[:, g, :count]
            seg_g = torch.gather(segments, 1, idx.unsqueeze(-1).expand(-1, -1, 4))
            factor_g = torch.gather(factors[g], 1, idx)
            per_video = kept[g]
        out.append(
            _log_support(
                frames[g], offsets[g], lengths[g], seg_g, factor_g, orientation_power, eps,
                per_video,
            )
        )
    return torch.stack(out, dim=1)


def _log_support(
    frame: torch.Tensor,
    offset: torch.Tensor,
    length: torch.Tensor,
    segments: torch.Tensor,
    per_segment: torch.Tensor,
    orientation_power: int,
    eps: float,
    per_video: list[int] | None = None,
) -> torch.Tensor:
    """``log(eps + support)`` of lines against segments, pairs ``(B, N, S)``.

    From line frames ``(B, 2N, 2)``, offsets ``(B, 2N)``, lengths ``(B, N)``, segments
    ``(B, S, 4)`` and per-segment factors ``w / |segment|^(2k)``, ``(B, S)``.
    ``per_video``: how many of the ``S`` segments are video ``b``'s own (the rest pad
    it to the batch's most, with factor 0).
    """
    nb, nl, ns = length.shape[0], length.shape[1], segments.shape[1]
    # ends end-major, (x1, y1) of all segments then (x2, y2): the products below come
    # out as contiguous (B, N, S) planes.
    ends = segments.reshape(nb, ns, 2, 2).transpose(1, 2).reshape(nb, 2 * ns, 2)
    bias = -offset.unsqueeze(-1)
    if per_video is None or min(per_video) == ns:
        proj = torch.baddbmm(bias, frame, ends.transpose(1, 2))  # (B, 2N, 2S)
    else:
        # Video by video on its own segments (a few small products): a matrix product
        # rounds by its shape, and these are the shapes the video has alone.
        proj = frame.new_zeros(nb, 2 * nl, 2, ns)
        for b, k in enumerate(per_video):
            if k:
                own = segments[b : b + 1, :k].reshape(1, k, 2, 2).transpose(1, 2)
                prod = torch.baddbmm(bias[b : b + 1], frame[b : b + 1],
                                     own.reshape(1, 2 * k, 2).transpose(1, 2))
                proj[b, :, :, :k] = prod.reshape(2 * nl, 2, k)
        proj = proj.reshape(nb, 2 * nl, 2 * ns)
    proj = proj.reshape(nb, nl, 2, 2, ns)
    p1, p2 = proj[:, :, 0, 0], proj[:, :, 0, 1]  # perpendicular distances / sigma
    t1, t2 = proj[:, :, 1, 0], proj[:, :, 1, 1]  # positions along the line, (B, N, S)
    # exp(-F / sigma); in place on fresh intermediates that no backward needs.
    decay = torch.exp((p1.abs() + p2.abs()).neg_())
    t_lo, t_hi = torch.minimum(t1, t2), torch.maximum(t1, t2)
    overlap = (torch.minimum(t_hi, length.unsqueeze(-1)) - t_lo.clamp(min=0.0)).clamp_(min=0.0)
    dt2 = (t_hi - t_lo).square()
    if orientation_power == 1:
        orient = dt2 * per_segment.unsqueeze(1)
    elif orientation_power == 2:
        orient = dt2.square() * per_segment.unsqueeze(1)
    else:
        orient = dt2.pow(orientation_power) * per_segment.unsqueeze(1)
    pairs = overlap.mul_(orient).mul_(decay)
    if per_video is None or min(per_video) == ns:
        total = pairs.sum(-1)
    else:
        # Each video summed over its own segments only: how ``sum`` rounds depends on
        # the length it reduces, and this way it is the length the video has alone.
        total = torch.stack([pairs[b, :, :k].sum(-1) for b, k in enumerate(per_video)])
    support = total / (length + 1.0)
    return torch.log(support.add_(eps))
