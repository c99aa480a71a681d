"""Fabrication: printable solids from motifs and scans (seed 000 §5), pure geometry."""
