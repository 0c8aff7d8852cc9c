"""Figures of the papers, drawn from a run's own data (matplotlib, Agg backend)."""
