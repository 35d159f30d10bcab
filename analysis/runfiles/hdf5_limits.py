"""What a file may reach: nothing outside itself, and nothing its bytes do not hold.

HDF5 lets a file lead elsewhere: an external link opens another file, external raw storage
(``create_dataset(..., external=[(path, 0, n)])``) reads a dataset's samples from any path
(``/etc/passwd``, a FIFO that blocks for good), a virtual dataset maps others' samples, and a
filter number HDF5 does not know makes it search ``HDF5_PLUGIN_PATH`` for a library and load
it. A run file needs none of them, so :func:`check_file` refuses a file holding any of them,
wherever it is, before a sample is read: on metadata alone (docs/reliability.md, "What a file
may reach"). A soft link stays: it names a path of the same file.

A dataset's declared size is also held against the bytes the file stores for it: a huge shape
with only a fill value (2^28 values in a tiny file) would be read as gigabytes of fill.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from h5py import h5d, h5l, h5z

from analysis.base.errors import RunFileError
from analysis.runfiles.hdf5_walk import Link, attributes, name_of, walk

#: Filters libhdf5 decodes itself (H5Zpublic.h), and h5py's LZF, which h5py registers from its
#: own code on import. Any other number names a plugin libhdf5 would search the disk for.
KNOWN_FILTERS: dict[int, str] = {
    h5z.FILTER_DEFLATE: "deflate",
    h5z.FILTER_SHUFFLE: "shuffle",
    h5z.FILTER_FLETCHER32: "fletcher32",
    h5z.FILTER_SZIP: "szip",
    h5z.FILTER_NBIT: "nbit",
    h5z.FILTER_SCALEOFFSET: "scaleoffset",
    h5z.FILTER_LZF: "lzf",
}
#: deflate cannot shrink data by more than 1032:1; a dataset whose declared size exceeds its
#: stored bytes by more than this is not real data (unwritten chunks, a forged shape) [-].
MAX_COMPRESSION_RATIO = 1100
#: Declared bytes a dataset outside the channels may hold beyond what it stores: a foreign
#: writer may leave a small dataset unwritten (read as its fill value); a 2^28-value shape of
#: fill is no recording [bytes].
UNBACKED_BYTES = 1 << 20
#: Where the channels are (their elements are samples in messages).
CHANNELS = "entry/channels/"
#: Groups whose datasets may be as long as a record: the channels (read under their own, cut-aware
#: budget), the truth (``bench view --truth`` checks it as it reads it) and the NXdata plot copy
#: (a link to a channel and its time axis, read by no command). Any other dataset is read whole
#: by someone (settings by a sweep's adoption), so its declared size must fit the budget.
RECORD_GROUPS = (CHANNELS, "entry/truth/", "entry/data/")


def leaves_file(ds: Any, plist: Any = None) -> str | None:
    """Why reading a dataset's values would leave its file, or None when it would not.

    Parameters
    ----------
    ds : h5py.h5d.DatasetID
        The open dataset (``h5py.Dataset.id``).
    plist : h5py.h5p.PropDCID, optional
        Its creation property list, when the caller has it already.

    Returns
    -------
    str or None
        "is a virtual dataset ...", "has external raw storage in 'FILE' ...", "uses filter N
        ...", or None.
    """
    plist = ds.get_create_plist() if plist is None else plist
    if plist.get_layout() == h5d.VIRTUAL:
        return "is a virtual dataset (its values are mapped from other datasets or files)"
    if plist.get_external_count() > 0:
        name = name_of(bytes(plist.get_external(0)[0]))
        return f"has external raw storage in '{name}' (its values live outside the file)"  # escaped by name_of
    for index in range(plist.get_nfilters()):
        code, _flags, _values, label = plist.get_filter(index)
        if code not in KNOWN_FILTERS:
            return (f"uses filter {code} ({name_of(bytes(label)) or 'unnamed'}), not one HDF5 decodes itself "
                    "(a plugin it would load from outside the file)")
    return None


def declared_bytes(ds: Any) -> int:
    """Bytes a dataset's values take once read: elements x their size in memory [bytes].

    (A variable-length string counts its pointer: its text lives in a global heap, whose
    size the file's own does bound.)
    """
    return int(ds.get_space().get_simple_extent_npoints()) * int(ds.dtype.itemsize)


def check_stored(ds: Any, part: str, path: Path, file_size: int, *, allowance: int = 0,
                 what: str = "values", plist: Any = None) -> int:
    """Refuse a dataset whose declared size its file cannot hold, before reading any of it.

    Parameters
    ----------
    ds : h5py.h5d.DatasetID
        The open dataset.
    part : str
        Its path for the message, without the leading slash.
    path : pathlib.Path
        The file.
    file_size : int
        The file's size [bytes].
    allowance : int
        Declared bytes allowed beyond the stored ones (a small unwritten dataset) [bytes].
    what : str
        What its elements are called in the message ("samples" for a channel).
    plist : h5py.h5p.PropDCID, optional
        Its creation property list, when the caller has it already.

    Returns
    -------
    int
        Its declared size [bytes].

    Raises
    ------
    RunFileError
        More declared bytes than stored ones (uncompressed), or than
        :data:`MAX_COMPRESSION_RATIO` times them (filtered), beyond ``allowance``.
    """
    try:
        count = int(ds.get_space().get_simple_extent_npoints())
        nbytes = count * int(ds.dtype.itemsize)  # the dtype is cached by h5py: the type is not
        stored = int(ds.get_storage_size())
        filtered = (ds.get_create_plist() if plist is None else plist).get_nfilters() > 0
    except Exception as exc:  # noqa: BLE001 - h5py's low-level calls raise several kinds
        raise RunFileError(path, part, f"unreadable ({exc})") from None
    limit = min(stored, file_size) * (MAX_COMPRESSION_RATIO if filtered else 1)
    if nbytes > max(limit, allowance):
        how = "compressed into" if filtered else "in"
        raise RunFileError(path, part, f"declares {count} {what} ({nbytes} bytes) {how} {stored} stored bytes "
                           f"of a {file_size}-byte file: truncated or forged")
    return nbytes


def check_budget(nbytes: int, part: str, path: Path, budget: int, what: str = "values") -> None:
    """Refuse reading ``nbytes`` [bytes] over the reading ``budget`` [bytes], naming both."""
    if nbytes > budget:
        raise RunFileError(path, part, f"{nbytes / 2**30:.2f} GiB of {what} once read, over the reading budget "
                           f"of {budget / 2**30:.2f} GiB (VIBROBENCH_READ_BUDGET_MB sets another)")


def check_file(fid: Any, path: Path, *, budget: int,
               then: Callable[[Any, list[tuple[bytes, int]]], None] | None = None) -> None:
    """Refuse a file that reaches outside itself or declares what it does not hold, on metadata alone.

    Every object and link of the file is looked at (:func:`analysis.runfiles.hdf5_walk.walk`), not only
    the parts a command reads: a file that leads elsewhere is refused as a whole.

    Parameters
    ----------
    fid : h5py.h5f.FileID
        The open file.
    path : pathlib.Path
        The file, for messages and its size.
    budget : int
        The reading budget [bytes]: no attribute, and no dataset outside :data:`RECORD_GROUPS`,
        may take more.
    then : callable, optional
        Called with each object and its attributes (name, stored bytes) once they have passed
        (the probe reads their values then, never before).

    Raises
    ------
    RunFileError
        An external or user-defined link, a dataset with external raw storage, a virtual
        dataset, a filter HDF5 would load as a plugin (:func:`leaves_file`); a dataset
        declaring more than it stores (:func:`check_stored`, with :data:`UNBACKED_BYTES` of
        allowance); an attribute larger than the file or than the budget, a dataset outside
        :data:`RECORD_GROUPS` larger than the budget.
    """
    file_size = path.stat().st_size
    for where, obj in walk(fid):
        part = where.strip("/")
        if isinstance(obj, Link):
            _check_link(obj, part, path)
            continue
        if isinstance(obj, h5d.DatasetID):
            _check_dataset(obj, part, path, file_size, budget)
        found = _check_attributes(obj, part, path, file_size, budget)
        if then is not None:
            then(obj, found)


def _check_dataset(ds: Any, part: str, path: Path, file_size: int, budget: int) -> None:
    try:
        plist = ds.get_create_plist()
        reason = leaves_file(ds, plist)
    except Exception as exc:  # noqa: BLE001 - a dataset that cannot be judged cannot be trusted
        raise RunFileError(path, part, f"unreadable ({exc})") from None
    if reason is not None:
        raise RunFileError(path, part, f"{reason}: a run file reads nothing outside itself")
    nbytes = check_stored(ds, part, path, file_size, allowance=UNBACKED_BYTES, plist=plist,
                          what="samples" if part.startswith(CHANNELS) else "values")
    if not part.startswith(RECORD_GROUPS):
        check_budget(nbytes, part, path, budget)


def _check_link(link: Link, part: str, path: Path) -> None:
    if link.kind == h5l.TYPE_SOFT:
        return  # a path of this same file, resolved by libhdf5 within it
    if link.kind == h5l.TYPE_EXTERNAL:
        what = f"an external link to '{link.target}'" if link.target else "an external link"  # escaped by name_of
    else:
        what = f"a user-defined link (class {link.kind})"
    raise RunFileError(path, part, f"is {what}: a run file reads nothing outside itself")


def _check_attributes(obj: Any, part: str, path: Path, file_size: int, budget: int) -> list[tuple[bytes, int]]:
    """An object's attributes (name, stored bytes), refused if one exceeds the file's size or the budget."""
    try:
        found = attributes(obj)
    except Exception:  # noqa: BLE001 - a damaged attribute table: the reader names it if it reads one
        return []
    for raw, size in found:
        where = f"{part}/@{name_of(raw)}" if part else f"@{name_of(raw)}"
        if size > file_size:  # an attribute's values are stored whole in the file
            raise RunFileError(path, where, f"declares {size} bytes of values in a {file_size}-byte file: forged")
        check_budget(size, where, path, budget)
    return found
