"""The stand: its settings and limits, the air supply, the acquisition and the run files."""
