"""Figures, plots and the demo report (the only places besides the CLI that draw)."""
