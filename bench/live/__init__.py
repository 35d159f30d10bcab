"""The live view: a run as blocks, streamed to rerun with its blueprint."""

import os as _os

# rerun's file sink logs a full disk as three lines of its own on stderr before the bench can say
# it in one (bench.live.rrd_file); a RUST_LOG the user set is left as it is
_os.environ.setdefault("RUST_LOG", "warn,re_log_encoding::rrd=off,re_sdk::recording_stream=off")
