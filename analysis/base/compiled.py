"""Compiled loops: built once ahead of time into an extension module, or compiled by numba when needed.

Why: numba compiles at run time and caches what it compiled, but a process that only loads
that cache still imports numba, llvmlite and numba's typing registries first, about a second
before the first line of work (docs/performance.md has the figures). So the few functions a
command calls from Python in its hot path are marked ``export=SIGNATURE``: the first process
that needs one builds its whole :class:`KernelSet` with numba's own ahead-of-time compiler
(``numba.pycc``) into an extension module in the cache folder, named by a hash of the set's
sources, and every later process imports that module (a millisecond, no numba).

Everything else stays numba at run time, as before: a function decorated here is compiled only
when it is first called from Python (or when a set is built). What a module holds under a
decorated name is always the object decorated here, before numba is loaded and after: once numba
is loaded each forwards to its numba object (a dispatcher, an intrinsic), and numba, compiling a
caller, types the name as that object (its ``_numba_type_``) and reads its options (``targetoptions``:
``inline="always"`` callees are inlined), so compiled callers compile against compiled callees.
No module's names are rewritten: which route a call from Python takes (the extension module or
numba) does not depend on what an earlier caller in the process loaded, only on whether the set has
its module, unless the process asks for numba's route throughout (:func:`run_by_numba`, what the
tests hold the module's numbers to). An exported function is the same code compiled by the same compiler with
the same options (an exported entry is a thin wrapper that calls the decorated function), so both
routes give the same numbers to the bit; the tests hold them to that.

The sets are built when the project is installed (``pip install``: ``setup.py`` runs
:mod:`bench.compile`, which builds each set into :data:`INSTALLED`, beside this file), so the
first run after the install imports them as every later one does. A set whose installed module
is not there or not for this source version, numba, numpy or CPU (a source edited since the
install, numba upgraded) is built by the first process that needs it into the cache folder, as
before, and says so on a terminal.

Without a C compiler (or with numba's ahead-of-time compiler missing) a set is not built: the
functions run as numba dispatchers, slower to start, same numbers. Each failed build's reason is
kept beside where the module would be (``<name>.failed``); after :data:`BUILD_ATTEMPTS` of them
the set is not tried again for that source version.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib
import importlib.machinery
import importlib.util
import os
import pickle
import shutil
import sys
import threading
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from analysis.base.atomic import fsync

#: Environment variable naming the folder of compiled code (default ``~/.cache/vibrobench``).
CACHE_ENV = "VIBROBENCH_CACHE"

#: Failed builds of one source version before its set is left to numba for good (a first failure
#: may be an interrupted compiler; a second is the toolchain). Deleting ``<name>.failed`` resets it.
BUILD_ATTEMPTS = 2

#: Free space a build needs in the cache folder [bytes]; with less the set runs by numba.
BUILD_SPACE = 64 * 2**20

#: Signature shorthands for :meth:`KernelSet.njit`'s ``export``: C-contiguous float64 vectors and
#: matrices, int64 vectors.
F1, F2, I1 = "float64[::1]", "float64[:, ::1]", "int64[::1]"


#: The folder of the modules built at install time (read-only at run time; may not exist).
INSTALLED = Path(__file__).resolve().parent / "_built"


def cache_root() -> Path:
    """The folder of all compiled code: ``$VIBROBENCH_CACHE``, or ``~/.cache/vibrobench``."""
    return Path(os.environ.get(CACHE_ENV) or Path.home() / ".cache" / "vibrobench")


def sets() -> tuple[KernelSet, ...]:
    """Every kernel set defined so far (by the modules imported), in order."""
    return tuple(_SETS)


def numba_loaded() -> bool:
    """Whether this process has loaded numba (then every decorated function has its numba object)."""
    return _STATE["numba"] is not None


class _Lazy:
    """Something numba makes when it is first needed (a jitted function, an intrinsic).

    Once made (:attr:`compiled`), an attribute the object does not have itself is the numba
    object's (a dispatcher's ``targetoptions``, ``signatures``, ``inspect_types``): numba reads
    them from the name a compiled caller uses, which stays this object.
    """

    def __init__(self, func: Callable[..., Any]) -> None:
        self.__name__: str = func.__name__
        self.__qualname__: str = func.__qualname__
        self.__module__ = func.__module__
        self.__doc__ = func.__doc__
        self.__wrapped__ = self.py_func = func
        self.compiled: Any = None

    def make(self, numba: ModuleType) -> Any:  # pragma: no cover - overridden
        raise NotImplementedError

    def __getattr__(self, name: str) -> Any:
        # only names not found on the object itself; never its own (half-built while unpickling)
        compiled = self.__dict__.get("compiled")
        if compiled is None or name.startswith("__"):
            raise AttributeError(f"{type(self).__name__!r} object {self.__dict__.get('__name__')!r} "
                                 f"has no attribute {name!r}")
        return getattr(compiled, name)

    def __reduce__(self) -> tuple[Any, ...]:
        # pickled by name, as a plain function is (a sweep's tasks cross process boundaries)
        try:
            found = _global(self.__module__, self.__qualname__)
        except (ImportError, AttributeError):
            found = None
        if found is not self:
            raise pickle.PicklingError(f"{self.__module__}.{self.__qualname__} is not this compiled function")
        return _global, (self.__module__, self.__qualname__)


class Jitted(_Lazy):
    """A function numba compiles when it is first called from Python; see the module's docstring.

    Called from Python it runs its set's extension module when it is exported and the module is
    (or can be) built, and otherwise its numba dispatcher, loading numba then.
    """

    def __init__(self, func: Callable[..., Any], options: dict[str, Any], kernels: KernelSet,
                 export: str | None) -> None:
        super().__init__(func)
        self.options, self.kernels, self.export = options, kernels, export
        self._call: Callable[..., Any] | None = None

    def make(self, numba: ModuleType) -> Any:
        """The numba dispatcher, cached in the set's folder (``_nrt`` dropped where numba lacks it)."""
        from numba.core.cpu import CPUTargetOptions

        options = dict(self.options)
        if "_nrt" in options and not hasattr(CPUTargetOptions, "_nrt"):
            # not public API: a numba without it compiles with the runtime (slower, same numbers)
            del options["_nrt"]
        numba.config.CACHE_DIR = str(self.kernels.numba_cache_dir())
        return numba.njit(**options)(self.py_func)

    def dispatcher(self) -> Any:
        """The function's numba dispatcher (numba is loaded if it is not yet)."""
        load_numba()
        return self.compiled

    @property
    def _numba_type_(self) -> Any:
        """The type numba gives the name in compiled code: its dispatcher's (numba's typeof reads it)."""
        if self.compiled is None:  # numba compiles only once loaded, and loading makes every dispatcher
            raise AttributeError("_numba_type_")
        return self.compiled._numba_type_

    def __call__(self, *args: Any) -> Any:
        """Run the module's function, or the dispatcher (resolved at the first call)."""
        call = self._call
        if call is None:
            by_module = self.export is not None and _STATE["route"] != "numba"
            module = self.kernels.extension() if by_module else None
            call = self._call = getattr(module, self.__name__) if module is not None else self.dispatcher()
        return call(*args)


class Intrinsic(_Lazy):
    """A ``numba.extending.intrinsic`` made when numba is loaded (its typing function imports numba)."""

    def make(self, numba: ModuleType) -> Any:
        """The intrinsic numba calls from compiled code."""
        from numba.extending import intrinsic

        return intrinsic(self.py_func)

    @property
    def _numba_type_(self) -> Any:
        """The type numba gives the name in compiled code: the intrinsic's function type.

        numba finds an intrinsic's type by the object in its typing registry, where this object is
        not: it is looked up for the intrinsic itself (whose typing and lowering numba registered).
        """
        if self.compiled is None:
            raise AttributeError("_numba_type_")
        from numba.core.registry import cpu_target

        context = cpu_target.typing_context
        context.refresh()  # the registry's new entries installed (compilation does it too)
        return context.resolve_value_type(self.compiled)

    def __call__(self, *args: Any) -> Any:
        """Refuse: an intrinsic exists only inside compiled code."""
        raise TypeError(f"{self.__name__} is a numba intrinsic: it can only be called from compiled code")


def _global(module: str, qualname: str) -> Any:
    """The object named ``qualname`` in ``module`` (how a decorated function is unpickled)."""
    obj: Any = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


#: Everything decorated so far, in order, every kernel set, and numba once loaded.
_REGISTRY: list[_Lazy] = []
_SETS: list[KernelSet] = []
_NUMBA_LOCK = threading.RLock()
_STATE: dict[str, Any] = {"numba": None, "route": "module"}


def intrinsic(func: Callable[..., Any]) -> Any:
    """``numba.extending.intrinsic``, made only when numba is loaded."""
    lazy = Intrinsic(func)
    return _register(lazy)


def _register(lazy: _Lazy) -> _Lazy:
    # the decorated name is the object itself whether numba is loaded or not: what a call from
    # Python runs does not depend on whether an earlier caller loaded numba
    with _NUMBA_LOCK:
        numba = _STATE["numba"]
        if numba is not None:
            lazy.compiled = lazy.make(numba)
        _REGISTRY.append(lazy)
    return lazy


def load_numba() -> ModuleType:
    """Import numba and make every decorated function's numba object (each forwards to its own).

    Numba resolves a compiled function's callees from its module's globals, where the decorated
    objects stay: it types each by its ``_numba_type_``, which is its numba object's.
    """
    with _NUMBA_LOCK:  # two threads must not make two dispatchers of one function
        return _load_numba()


def run_by_numba(enabled: bool = True) -> None:
    """Run every decorated function called from Python by its numba dispatcher (numba is loaded), or no longer.

    While it is on, this process uses no extension module: how the tests hold the two routes to the
    same numbers, and how the start-up benchmark times numba's. Loading numba alone (a study calling a
    function that is not exported) leaves each exported function on its module where it has one.

    Parameters
    ----------
    enabled : bool
        True: numba's route from now on; False: back to each set's module where it has one.
    """
    with _NUMBA_LOCK:
        if enabled:
            _load_numba()
        _STATE["route"] = "numba" if enabled else "module"
        for lazy in _REGISTRY:
            if isinstance(lazy, Jitted):
                lazy._call = None  # resolved again at its next call, by the route now in force


def _load_numba() -> ModuleType:
    loaded = _STATE["numba"]
    if loaded is not None:
        return loaded
    # Intel's SVML (where the icc_rt package is installed) would replace the C library's
    # functions in vectorised loops, with other last bits than on a machine without it
    os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")
    import numba

    _cache_failures_are_not_errors()

    for lazy in _REGISTRY:
        lazy.compiled = lazy.make(numba)
    _STATE["numba"] = numba
    return numba


def _cache_failures_are_not_errors() -> None:
    """Let numba compile on when it cannot write its disk cache (full disk, read-only folder).

    numba raises the OSError from its cache writer out of the compilation, so a full cache folder
    made every run fail with a 75-line traceback; its cache only saves the next process's compile.
    """
    from numba.core import caching

    save = caching.Cache.save_overload
    if getattr(save, "_vibrobench", False):
        return

    @functools.wraps(save)
    def save_overload(self: Any, sig: Any, data: Any) -> None:
        with contextlib.suppress(OSError):
            save(self, sig, data)

    save_overload._vibrobench = True  # type: ignore[attr-defined]
    caching.Cache.save_overload = save_overload  # type: ignore[method-assign]


@functools.cache
def _cpu() -> bytes:
    """What names this machine's CPU model and instruction set (Linux: /proc/cpuinfo's first entry).

    Not ``platform.processor()``: on Linux it runs ``uname -p`` in a subprocess, 50 ms of a run.
    """
    try:
        first = Path("/proc/cpuinfo").read_text().split("\n\n", 1)[0]
    except OSError:
        first = ""
    keys = ("model name", "flags", "features", "cpu model", "isa")
    picked = [line for line in first.splitlines() if line.split(":")[0].strip().lower() in keys]
    machine = os.uname().machine if hasattr(os, "uname") else sys.platform
    return "\n".join([machine, *picked]).encode()


def _numba_version_source() -> bytes:
    """The bytes of numba's version file, found without importing numba."""
    spec = importlib.util.find_spec("numba")
    if spec is None or not spec.submodule_search_locations:
        return b"no numba"
    path = Path(next(iter(spec.submodule_search_locations))) / "_version.py"
    return path.read_bytes() if path.exists() else b"numba"


class KernelSet:
    """The compiled functions of one part of the project, and its extension module.

    Parameters
    ----------
    name : str
        Short name, part of the module's name (``device``, ``sensors``, ``dsp``).
    sources : sequence of Path
        Every file whose code is compiled into the set's functions (callees inlined from other
        files included): the set's hash, so editing any of them builds it again.
    modules : sequence of str
        The modules that define the set's exported functions, imported before a build.
    use_nrt : bool
        Whether the functions need numba's runtime (they allocate arrays).
    """

    def __init__(self, name: str, sources: Sequence[Path], modules: Sequence[str], *, use_nrt: bool = True) -> None:
        self.name, self.sources, self.modules, self.use_nrt = name, tuple(sources), tuple(modules), use_nrt
        self.exports: dict[str, Jitted] = {}
        self._module: ModuleType | None | bool = False  # False: not looked for yet
        _SETS.append(self)

    @functools.cached_property
    def digest(self) -> str:
        """Hash of the set's sources, this file, numba's and numpy's versions, the interpreter and the CPU."""
        import numpy

        h = hashlib.sha256()
        for path in (*self.sources, Path(__file__)):
            h.update(Path(path).read_bytes())
        h.update(_numba_version_source())
        h.update(_cpu())
        h.update(f"{numpy.__version__} {sys.implementation.cache_tag} {self.use_nrt}".encode())
        return h.hexdigest()[:16]

    @property
    def module_name(self) -> str:
        """The extension module's import name."""
        return f"_vibrobench_{self.name}_{self.digest}"

    def path(self, folder: Path | None = None) -> Path:
        """Where the extension module is (or would be) kept: in ``folder``, by default the cache's."""
        return (folder or cache_root() / "compiled") / (self.module_name + importlib.machinery.EXTENSION_SUFFIXES[0])

    def found(self) -> Path | None:
        """The module's file where one is there: the one built at install, else the cache's."""
        for path in (self.path(INSTALLED), self.path()):
            if path.exists():
                return path
        return None

    def numba_cache_dir(self) -> Path:
        """Numba's own cache folder for the set's functions (the hash covers callees in other files)."""
        return cache_root() / f"numba-{self.name}-{self.digest}"

    def njit(self, func: Callable[..., Any] | None = None, *, export: str | None = None, **options: Any) -> Any:
        """Decorate ``func`` as ``numba.njit(**options)``; ``export`` (a numba signature) puts it in the module.

        An exported function must take and return what its signature says (C-contiguous float64
        arrays for ``float64[::1]``: the extension module does not convert).
        """
        if func is None:
            return lambda f: self.njit(f, export=export, **options)
        if not self.use_nrt:
            # compiled at run time without numba's runtime too: numba's disk cache keeps one
            # compilation per signature, and a build would link a run time's (with the runtime)
            # into a module without it, which then does not import
            options = {"_nrt": False, **options}
        lazy = Jitted(func, options, self, export)
        if export is not None:
            if func.__name__ in self.exports:
                raise ValueError(f"two exported functions named {func.__name__} in the {self.name} set")
            self.exports[func.__name__] = lazy
        return _register(lazy)

    def built(self) -> bool:
        """Whether the extension module is there (no import, no build)."""
        return self._module not in (False, None) or self.found() is not None

    def extension(self) -> ModuleType | None:
        """The set's extension module, built first if it is missing; None where it cannot be built.

        The first build builds every set the process has imported (each under its own lock), and
        the next process finds them all. A set found built while another imported set is not (its
        sources changed) builds that one too. A process that had loaded numba before builds
        nothing: its dispatchers may hold code numba compiled at run time with its runtime, which
        a build would link into a module without it (a set of ``use_nrt=False``: the module would
        not import); it runs by numba, and the next process builds.
        """
        if self._module is False:
            self._module = self._load()
            # this set's module missing, or another imported set's (its sources changed since its
            # build): built now, all of them, or that set's loops would run uncompiled for good
            # wherever their records are short
            missing = self._module is None or any(k._module is False and k.found() is None for k in _SETS)
            if missing and _STATE["numba"] is None:
                _announce_build()
                for kernels in _SETS:
                    if kernels._module is False or kernels is self:
                        kernels._module = kernels._load() or kernels._build()
        return self._module if isinstance(self._module, ModuleType) else None

    def _load(self) -> ModuleType | None:
        for path in (self.path(INSTALLED), self.path()):
            module = self._load_from(path)
            if module is not None:
                return module
        return None

    def _load_from(self, path: Path) -> ModuleType | None:
        if not path.exists():
            return None
        if not _intact(path):
            # a module cut short (a crash mid-write, a full disk) would be mapped and crash the
            # process with SIGBUS on every later run: built again under the lock instead
            _say_once(path, f"vibrobench: the compiled module {path.name} is damaged; building it again")
            return None
        try:
            loader = importlib.machinery.ExtensionFileLoader(self.module_name, str(path))
            spec = importlib.util.spec_from_file_location(self.module_name, path, loader=loader)
            assert spec is not None
            module = importlib.util.module_from_spec(spec)
            loader.exec_module(module)
        except (ImportError, OSError):
            return None  # damaged or built for another numpy: built again under the lock
        if not all(hasattr(module, name) for name in self.exports):
            return None
        return module

    def build_into(self, folder: Path) -> str | None:
        """Build the set's module into ``folder`` (the install's build); None, or why it failed.

        The same build as a run's, under the same lock, with its reason kept the same way; only
        the folder differs. Numba's own cache goes where :func:`cache_root` says.
        """
        path = self.path(folder)
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with _locked(folder / ".lock"):
                if self._load_from(path) is None:
                    self._compile(path)
                    if self._load_from(path) is None:
                        return f"the module built at {path} does not import"
        except Exception as exc:  # the install goes on: a run builds the set where it can
            return f"{type(exc).__name__}: {' '.join(str(exc).split())}"
        return None

    def _build(self) -> ModuleType | None:
        path = self.path()
        failed = path.with_name(path.name + ".failed")
        with contextlib.suppress(OSError):
            if len(failed.read_text().splitlines()) >= BUILD_ATTEMPTS:
                return None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if shutil.disk_usage(path.parent).free < BUILD_SPACE:
                return None  # a build would fail at its end, a minute later, on every run: numba instead
            with _locked(path.parent / ".lock"):
                module = self._load()  # another process may have built it while this one waited
                if module is None:
                    self._compile(path)
                    module = self._load()
                    if module is None:
                        raise ImportError(f"the module built at {path} does not import")
        except OSError:
            return None  # the folder, not the toolchain (no room, no permission): tried again next time
        except Exception as exc:  # the toolchain failed (or was interrupted): numba at run time instead
            with contextlib.suppress(OSError), open(failed, "a") as log:
                log.write(f"{type(exc).__name__}: {' '.join(str(exc).split())}\n")
            return None
        return module

    def _compile(self, path: Path) -> None:
        load_numba()
        for name in self.modules:
            importlib.import_module(name)
        import tempfile

        with tempfile.TemporaryDirectory(dir=path.parent, prefix=".build-") as tmp, warnings.catch_warnings():
            # "pending deprecation" since numba 0.57, with no replacement yet; should it go, the
            # build fails and the set runs by numba (docs/performance.md)
            warnings.simplefilter("ignore")
            # numba's ahead-of-time compiler tries the C compiler as it starts: its output too
            with _compiler_output(Path(tmp) / "compiler.log"):
                cc = self._compiler(tmp)
                cc.compile()
            built = Path(tmp) / cc.output_file
            fsync(built)
            # the digest first, then the module, each renamed into place only once on disk
            digest = Path(tmp) / "digest"
            digest.write_text(_sha256(built))
            fsync(digest)
            os.replace(digest, _digest_path(path))
            os.replace(built, path)
            fsync(path.parent)

    def _compiler(self, output_dir: str) -> Any:
        """The ahead-of-time compiler (``numba.pycc.CC``) set up for the set's exports."""
        from numba.core import sigutils
        from numba.pycc import CC

        cc = CC(self.module_name)
        cc.use_nrt = self.use_nrt
        # this CPU's instructions, as numba's run-time compiler uses (the generic x86-64 target has
        # no fused multiply-add: the model's polynomials would call libm's fma, 1.8x slower); the
        # hash names the CPU, so a cache shared with another kind of machine builds its own
        cc.target_cpu = "host"
        for name, lazy in self.exports.items():
            args, _ = sigutils.normalize_signature(lazy.export)
            cc.export(name, lazy.export)(_entry(name, len(args), lazy.dispatcher()))
        cc.output_dir = output_dir
        return cc


def _digest_path(path: Path) -> Path:
    """Where the SHA-256 of a built module is kept (beside it)."""
    return path.with_name(path.name + ".sha256")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _intact(path: Path) -> bool:
    """Whether the module at ``path`` is the one its build wrote (its digest matches; ~1 ms)."""
    try:
        return _digest_path(path).read_text().strip() == _sha256(path)
    except OSError:
        return False


_SAID: set[str] = set()


def _say_once(path: Path, line: str) -> None:
    """One line on stderr about ``path``, once per process."""
    if str(path) not in _SAID:
        _SAID.add(str(path))
        sys.stderr.write(line + "\n")


@contextlib.contextmanager
def _compiler_output(log: Path) -> Iterator[None]:
    """The C compiler's and linker's output (its own processes write to fds 1 and 2) into ``log``.

    A failed build's reason goes to ``<module>.failed`` (the exception, with the log's last
    lines); a run's terminal shows none of it.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with open(log, "wb") as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield
        except OSError:
            raise  # the folder (no room, no permission), not the toolchain: not counted as a failure
        except Exception as exc:
            tail = " | ".join(log.read_text(errors="replace").strip().splitlines()[-3:])
            raise RuntimeError(f"{type(exc).__name__}: {exc}" + (f" ({tail})" if tail else "")) from exc
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def _announce_build() -> None:
    """Say on a terminal, before it starts, that the first build takes a while (once per process).

    Only on a terminal: a script's or a test's stderr stays the command's own lines.
    """
    if _STATE.get("announced") or not (sys.stderr and sys.stderr.isatty()):
        return
    _STATE["announced"] = True
    sys.stderr.write("vibrobench: compiling the model and the instruments for this machine, once "
                     "(about a minute; later runs take a second)\n")
    sys.stderr.flush()


def _entry(name: str, n_args: int, target: Any) -> Callable[..., Any]:
    """A function of ``n_args`` arguments that calls ``target``: what the module exports.

    numba's ahead-of-time compiler compiles an exported function with its own options (Python's
    error model among them); through this wrapper the work is done by ``target``, compiled with
    the options it was decorated with, as at run time.
    """
    params = ", ".join(f"a{i}" for i in range(n_args))
    namespace: dict[str, Any] = {"_target": target}
    exec(f"def {name}({params}):\n    return _target({params})\n", namespace)  # noqa: S102 - names are ours
    return namespace[name]


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``path``: one build at a time (a killed builder's lock is released)."""
    import fcntl  # POSIX: where it is missing, so is numba's toolchain here

    with open(path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
