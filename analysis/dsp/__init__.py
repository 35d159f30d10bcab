"""The signal-processing pieces the instruments and the analysis share, light to import.

:mod:`~analysis.dsp.lite` (filters, resampling, scipy's algorithms written out),
:mod:`~analysis.dsp.elementary` (cos, sin, exp, log, tanh from + - * /, the same bits on every
CPU) and :mod:`~analysis.dsp.blocks` (decimation by block means). The one implementation both the
instruments (``sensors``, which import nothing else of the analysis but :mod:`analysis.base`) and
the analysis use; of the project it imports only :mod:`analysis.base` (import-linter contracts).
"""
