"""The few signal-processing pieces the run and analyse paths need, light to import: :mod:`dsp.lite`.

Beside ``sensors`` and ``analysis`` (which may not import each other), so both use one
implementation; it imports neither them nor ``bench``.
"""
