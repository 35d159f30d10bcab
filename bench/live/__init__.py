"""The live view: a run as blocks, streamed to rerun with its blueprint.

Importing it changes nothing in the process: rerun's log filter is set only while rerun loads
(:func:`bench.live.rrd_file.quiet_sink_logs`).
"""
