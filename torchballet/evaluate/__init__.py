"""Evaluation: metrics, segmentation scores and studies that return plain dicts."""
