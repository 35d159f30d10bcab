"""Other formats in and out: importers (UFF58, PULSE MATLAB, CSV) and exporters (UFF58, .mat, CSV).

A measured recording becomes a run file through :mod:`~analysis.exchange.importers` (and then
reads as any other); a run file's channels and spectra leave for ME'scope, PULSE, MATLAB or a
spreadsheet through :mod:`~analysis.exchange.exporters`.
"""
