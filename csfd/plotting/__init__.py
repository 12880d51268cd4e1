"""Figures drawn by the command-line tools (matplotlib, Agg backend)."""
