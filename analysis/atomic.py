"""Replace a file all at once or not at all.

Used wherever the analysis writes a file (imports, write-back): the new content is built
under a temporary name in the destination folder (same file system, so the final
:func:`os.replace` is atomic) and only moved into place once complete.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_target(path: Path, *, copy_of: Path | None = None) -> Iterator[Path]:
    """Yield a temporary path that replaces ``path`` when the block ends without error.

    Parameters
    ----------
    path : pathlib.Path
        The file to create or replace.
    copy_of : pathlib.Path, optional
        Start the temporary file as a byte copy of this file (to modify a file safely).
    """
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        if copy_of is not None:
            shutil.copyfile(copy_of, tmp)
            mode = copy_of.stat().st_mode & 0o777
        else:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask  # mkstemp makes 0600; give the file the usual mode
        yield tmp
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
