"""The estimators of ``bench analyze`` and their composition into one file's analysis.

Pure functions of arrays and a sample rate [Hz], one module per family: the spectrum's line
(:mod:`~analysis.estimators.spectrum`, :mod:`~analysis.estimators.sinefit`,
:mod:`~analysis.estimators.harmonics`), crests and troughs (:mod:`~analysis.estimators.peaks`),
the regime (:mod:`~analysis.estimators.regime`), the spin (:mod:`~analysis.estimators.rotation`);
composed per channel by :mod:`~analysis.estimators.oscillation`, per file by
:mod:`~analysis.estimators.pipeline`, per held segment by :mod:`~analysis.estimators.transitions`,
into the typed results of :mod:`~analysis.estimators.results`, which
:mod:`~analysis.estimators.writeback` stores in a run file.
"""
