"""The catalogue of runs: every run file of a folder with its settings and analysis, kept beside them.

:mod:`~analysis.catalogue.entries` builds one file's entry from the file alone (its stamp, status,
settings, channels, analysis) and its listing row in lab units; :mod:`~analysis.catalogue.store`
keeps a folder's entries in an SQLite database in that folder, a cache that is rebuilt when
missing, damaged or stale; :mod:`~analysis.catalogue.folder` lists a folder up to date and is the
hook of the writers and the analysis; :mod:`~analysis.catalogue.where` parses and evaluates the
listing's filters and sort keys (never as SQL).
"""

from analysis.catalogue.folder import Listing, catalogue, record, runs_frame

__all__ = ["Listing", "catalogue", "record", "runs_frame"]
