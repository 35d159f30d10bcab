"""PULSE-style spectra: the FFT analyser, its windows, triggers and run-up (spectrogram).

What an acoustics and vibration engineer expects of an FFT analyser: averaged autospectra, PSD,
FRF and coherence with PULSE's spans and line counts (:mod:`~analysis.pulse.fft_analyser`), the
windows and their corrections (:mod:`~analysis.pulse.windows`), level and edge triggers
(:mod:`~analysis.pulse.trigger`) and the run-up from rest (:mod:`~analysis.pulse.runup`); a run
file's spectra, FRF and run-up as pandas DataFrames (:mod:`~analysis.pulse.frames`).
"""
