"""The live view: a run as blocks, streamed to rerun with its blueprint."""
