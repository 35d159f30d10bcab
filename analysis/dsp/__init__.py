"""The few signal-processing pieces the run and analyse paths need, light to import: :mod:`analysis.dsp.lite`.

The one implementation both the instruments (``sensors``, which import nothing else of the
analysis) and the analysis use; it imports nothing of the project (import-linter contracts).
"""
