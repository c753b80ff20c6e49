"""Markdown tables from the plain dicts of the studies (for docs/results)."""

from __future__ import annotations

from typing import Any

__all__ = ["markdown_table", "world_study_markdown"]


def markdown_table(rows: list[dict[str, Any]], columns: list[tuple[str, str]]) -> str:
    """A Markdown table of ``rows`` with ``columns`` as ``(key, heading)`` pairs.

    Example:
        >>> print(markdown_table([{"a": 1, "b": 2.5}], [("a", "A"), ("b", "B")]))
        | A | B |
        | --- | --- |
        | 1 | 2.5 |
    """
    head = "| " + " | ".join(h for _, h in columns) + " |"
    rule = "| " + " | ".join("---" for _ in columns) + " |"
    body = [
        "| " + " | ".join("" if r.get(k) is None else str(r.get(k)) for k, _ in columns) + " |"
        for r in rows
    ]
    return "\n".join([head, rule, *body])


def world_study_markdown(result: dict[str, Any]) -> str:
    """The tables of :func:`~torchballet.evaluate.tracking.world_study`'s result."""
    s = result["settings"]
    err = [
        ("mean_error_pct_arm", "error (% arm)"),
        ("lost_frames_pct", "lost (%)"),
        ("ratio_to_baseline", f"x {s['baseline']}"),
    ]
    out = [
        f"Tuning world: `{s['tuning_world']}`; held out: "
        + ", ".join(f"`{w}`" for w in s["held_out_worlds"])
        + f". Views {', '.join(s['views'])}; tracker seeds {s['seeds']}; "
        f"P = {s['n_particles']}; {s['image'][0]}x{s['image'][1]}.",
        "",
        "Per preset, source (synthetic or CMU) and role (pooled over motions, worlds, views "
        "and seeds):",
        "",
        markdown_table(
            result["by_role"],
            [("source", "motion"), ("role", "world"), ("preset", "preset"), *err,
             ("runs", "runs"), ("runs_with_lost_frames", "runs with a loss")],
        ),
        "",
        "Per world (pooled over motions, views and seeds; worst video = largest ratio to "
        "the baseline over motion x view):",
        "",
        markdown_table(
            result["table"],
            [("world", "world"), ("role", "role"), ("preset", "preset"), *err,
             ("worst_video_ratio", "worst video ratio")],
        ),
        "",
        "Per video (mean over seeds; range of the per-seed errors):",
        "",
        markdown_table(
            result["videos"],
            [("motion", "motion"), ("world", "world"), ("view", "view"), ("preset", "preset"),
             *err, ("error_range_pct_arm", "seed range (% arm)")],
        ),
    ]
    if result.get("confidence"):
        out += [
            "",
            f"Confidence as a detector of lost frames (threshold chosen in "
            f"`{s['tuning_world']}` at <= {100 * s['max_false_alarm']:g}% false alarms, "
            "applied to the held-out worlds; 'best' = the oracle threshold on the held-out "
            "worlds):",
            "",
        ]
        rows = []
        for c in result["confidence"]:
            best = c.get("held_out_best_at_budget") or {}
            rows.append({**c, "best_det": best.get("detection_rate"),
                         "best_fa": best.get("false_alarm_rate")})
        out.append(
            markdown_table(
                rows,
                [("preset", "preset"), ("signal", "signal"), ("threshold", "threshold"),
                 ("threshold_from", "from"), ("held_out_detection_rate", "detection"),
                 ("held_out_false_alarm_rate", "false alarms"), ("held_out_auc", "AUC"),
                 ("held_out_lost_frames", "lost frames"), ("best_det", "best detection"),
                 ("best_fa", "its false alarms")],
            )
        )
    return "\n".join(out)
