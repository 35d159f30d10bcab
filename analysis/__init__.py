"""The analysis pipeline: reads any run file, real or simulated, the same way.

It never imports the simulator (``bench``) or the instruments (``sensors``) and never
opens ``/entry/truth``.
"""
