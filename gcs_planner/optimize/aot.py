"""The planner's numba kernels, loaded in milliseconds: a lazy ``njit`` and an ahead-of-time build.

Why: ``import numba`` costs 0.25-0.6 s on this 2-core machine and numba's first call of a kernel
cached on disk 0.3-0.6 s more (it sets up its typing and lowering registries, ~190 modules),
so a ``gcs-planner plan`` process whose planner takes 0.15-0.4 s spent about 1 s on numba before
the first iteration.  Two parts:

* :func:`njit` is the decorator of ``model/kernels.py``, ``optimize/hunt.py`` and
  ``optimize/fastclip.py`` in place of ``numba.njit``, with the same options.  It returns a
  :class:`LazyKernel` and imports nothing.  A kernel given ``aot="<numba signature>"`` runs, from
  its first call on, the function of the **ahead-of-time module**: every such kernel compiled
  once by ``numba.pycc`` into one extension module in the numba cache folder
  (``numba_cache.cache_dir() / "aot" / <key>``), with the options its ``njit`` has (``fastmath``,
  ``error_model``, ...) and the host CPU's name and features (what numba's JIT compiles for), so
  its results are the JIT's bit for bit (``tests/optimize/test_aot.py``).  Loading it imports
  neither numba nor llvmlite: ~1 ms.  Any other kernel, or a call whose arrays do not have the
  declared dtype, dimension and C layout, goes to numba's JIT dispatcher (``cache=True`` as
  before), made on first need for every kernel of that module at once (so kernels calling each
  other see real dispatchers).  Attribute access (``.py_func``, ``.signatures``, ``._cache``) is
  the dispatcher's.
* The module is built on the first call of an ``aot`` kernel when it is missing (the first run
  after install or after a change of a kernel's source, numba, llvmlite, numpy, Python or CPU:
  all are in the key): numba compiles the kernels and the C compiler links them, 17-80 s on
  this shared 2-core machine depending on its load (a cold JIT cache of the default plan's
  kernels: 5-40 s), under a file lock (concurrent first runs wait for one
  build).  :func:`will_build` tells a command to say so first.  When the build fails (no C
  compiler, numba without ``pycc``), one ``RuntimeWarning`` names the reason, a marker keeps
  later runs from retrying for the same key, and the JIT serves.

``GCS_KERNELS=jit`` in the environment uses numba's JIT for every kernel (the tests compare the
two paths).  Delete ``<cache>/aot`` to rebuild.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import json
import os
import sys
from pathlib import Path
from typing import Any, Callable

ENV = "GCS_KERNELS"  # "jit": numba's JIT dispatchers only; unset or "aot": the built module
#: the modules whose ``aot`` kernels go into the ahead-of-time module (their sources are in the key)
AOT_MODULES = ("gcs_planner.model.kernels", "gcs_planner.optimize.hunt", "gcs_planner.optimize.fastclip")
EXT_NAME = "_gcs_kernels"
META = "kernels.json"

_LAZY: dict[str, list["LazyKernel"]] = {}  # module name -> its lazy kernels, in definition order
_MATERIALISED: set[str] = set()
_TABLE: dict[str, tuple[Callable, list]] | None = None  # export name -> (function, arg specs)


def njit(*args: Any, aot: str | None = None, **options: Any):
    """``numba.njit`` without importing numba: ``@njit(cache=True, fastmath=True, aot="f8[:](f8[:])")``.

    ``aot`` the kernel's one signature in the ahead-of-time module (numba's string syntax, arrays
    C-contiguous); without it the kernel always runs under numba's JIT."""
    if args and callable(args[0]) and len(args) == 1:
        return LazyKernel(args[0], options, aot)
    if args:
        raise TypeError("njit takes the function or keyword options only")
    return lambda fn: LazyKernel(fn, options, aot)


class LazyKernel:
    """A kernel whose numba object is made on first need (see the module docstring)."""

    def __init__(self, py_func: Callable, options: dict, aot: str | None):
        self.py_func = py_func
        self.options = dict(options)
        self.aot = aot
        self.module = py_func.__module__
        self.__name__ = py_func.__name__
        self.__qualname__ = py_func.__qualname__
        self.__doc__ = py_func.__doc__
        self.__wrapped__ = py_func
        self._fn: Callable | None = None
        _LAZY.setdefault(self.module, []).append(self)

    @property
    def export_name(self) -> str:
        return f"{self.module.rsplit('.', 1)[-1]}__{self.__name__}"

    def __call__(self, *args: Any) -> Any:
        fn = self._fn
        if fn is None:
            fn = self._fn = self._resolve()
        return fn(*args)

    def _resolve(self) -> Callable:
        if self.aot is not None:
            entry = aot_table().get(self.export_name)
            if entry is not None:
                return _checked(entry[0], entry[1], self)
        return self.dispatcher

    @property
    def dispatcher(self):
        """numba's JIT dispatcher of this kernel (made, with its module's, on first access)."""
        d = self.__dict__.get("_dispatcher")
        if d is None:
            materialise(self.module)
            d = self.__dict__["_dispatcher"]
        return d

    def __getattr__(self, name: str) -> Any:  # the dispatcher's attributes: signatures, _cache, ...
        if name.startswith("__") or name in ("_dispatcher", "_fn"):
            raise AttributeError(name)
        return getattr(self.dispatcher, name)

    def __repr__(self) -> str:
        return f"<lazy kernel {self.module}.{self.__name__}>"


def _checked(fn: Callable, specs: list, kernel: LazyKernel) -> Callable:
    """``fn`` (the ahead-of-time function) behind a check of the array arguments: a call whose
    arrays are not of the declared dtype / ndim / C layout goes to the JIT dispatcher (the
    compiled function would read them wrongly).  ~2-3 us per call."""
    import numpy as np

    arrays = [(i, np.dtype(s[1]), int(s[0])) for i, s in enumerate(specs) if s is not None]

    def call(*args: Any) -> Any:
        for i, dt, nd in arrays:
            a = args[i]
            if type(a) is not np.ndarray or a.dtype != dt or a.ndim != nd or not a.flags.c_contiguous:
                return kernel.dispatcher(*args)
        return fn(*args)

    call.__name__ = kernel.__name__
    call.__wrapped__ = fn
    return call


def materialise(module: str) -> None:
    """Make numba's dispatcher of every lazy kernel of ``module``; the module's globals of the
    kernels without ``aot`` (helpers, JIT-only kernels) become those dispatchers, so numba
    resolves the calls between kernels.  Imports numba (0.3-0.6 s the first time)."""
    if module in _MATERIALISED:
        return
    from gcs_planner.optimize.numba_cache import configure

    configure()  # before the first numba.njit: cache in the user's folder, not the package
    import numba

    mod = sys.modules[module]
    for k in _LAZY.get(module, []):
        d = numba.njit(**k.options)(k.py_func)
        k.__dict__["_dispatcher"] = d
        if k.aot is None and getattr(mod, k.__name__, None) is k:
            setattr(mod, k.__name__, d)
    _MATERIALISED.add(module)


# ------------------------------------------------------------------ the ahead-of-time module

def enabled() -> bool:
    """False when ``GCS_KERNELS=jit``."""
    return os.environ.get(ENV, "").strip().lower() != "jit"


def _first_cpu_block() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            lines = []
            for line in f:
                if not line.strip():
                    break
                if line.startswith(("model name", "flags", "Features", "CPU part", "cpu model")):
                    lines.append(line.strip())
            return "\n".join(lines)
    except OSError:
        return ""


def build_key() -> str:
    """16 hex digits: the kernel sources, this file, numba / llvmlite / numpy / Python, the
    platform, the CPU (``/proc/cpuinfo``'s first model and flags) and numba's ``NUMBA_*``
    settings (but the cache folder).  Reads files only; imports nothing heavy."""
    import numpy as np

    h = hashlib.sha256()
    for mod in (*AOT_MODULES, __name__):
        try:
            spec = importlib.util.find_spec(mod)
        except ModuleNotFoundError:  # a partial install (its parent package missing): the build will say so
            spec = None
        h.update(Path(spec.origin).read_bytes() if spec and spec.origin else mod.encode())
    for pkg in ("numba", "llvmlite"):
        spec = importlib.util.find_spec(pkg)
        if spec is None or not spec.origin:
            h.update(b"-")
            continue
        version = Path(spec.origin).parent / "_version.py"
        h.update(version.read_bytes() if version.exists() else str(os.stat(spec.origin).st_mtime_ns).encode())
    h.update("|".join([np.__version__, sys.version, sys.platform, getattr(os, "uname", lambda: ("",) * 5)()[4],
                       _first_cpu_block()]).encode())
    h.update(repr(sorted((k, v) for k, v in os.environ.items()
                         if k.startswith("NUMBA_") and k != "NUMBA_CACHE_DIR")).encode())
    return h.hexdigest()[:16]


def aot_dir() -> Path:
    from gcs_planner.optimize.numba_cache import cache_dir

    return cache_dir() / "aot"


def _paths() -> tuple[Path, Path]:
    key = build_key()
    root = aot_dir()
    return root / key, root / f"{key}.failed"


def will_build() -> bool:
    """True when the next call of an ``aot`` kernel builds the module (enabled, not built for this
    key, no failed build recorded): a command says it is compiling before it starts."""
    if not enabled() or _TABLE is not None:
        return False
    built, failed = _paths()
    return not (built / META).exists() and not failed.exists()


def aot_table() -> dict[str, tuple[Callable, list]]:
    """Export name -> (function, arg specs) of the ahead-of-time module, built first if missing;
    empty when disabled or when the build failed.  Loaded once per process."""
    global _TABLE
    if _TABLE is None:
        _TABLE = _load_or_build() if enabled() else {}
    return _TABLE


def _load_or_build() -> dict[str, tuple[Callable, list]]:
    built, failed = _paths()
    if not (built / META).exists():
        if failed.exists():
            return {}
        built.parent.mkdir(parents=True, exist_ok=True)
        with open(built.parent / f"{built.name}.lock", "a+") as lock:
            try:
                import fcntl

                fcntl.flock(lock.fileno(), fcntl.LOCK_EX)  # a concurrent first run waits for this build
            except ImportError:  # pragma: no cover - not POSIX
                pass
            if not (built / META).exists() and not failed.exists():
                try:
                    _build(built)
                except Exception as exc:  # no C compiler, no numba.pycc, ...: the JIT serves
                    import warnings

                    reason = f"{type(exc).__name__}: {exc}".strip().splitlines()[0][:300]
                    failed.write_text(reason + "\n", encoding="utf-8")
                    warnings.warn(f"gcs-planner: the ahead-of-time kernel build failed ({reason}); "
                                  "numba's JIT is used instead", RuntimeWarning, stacklevel=3)
                    return {}
            if failed.exists():
                return {}
    return _load(built)


def _load(built: Path) -> dict[str, tuple[Callable, list]]:
    import importlib.machinery

    meta = json.loads((built / META).read_text(encoding="utf-8"))
    path = built / meta["file"]
    loader = importlib.machinery.ExtensionFileLoader(EXT_NAME, str(path))
    spec = importlib.util.spec_from_file_location(EXT_NAME, str(path), loader=loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return {name: (getattr(mod, name), specs) for name, specs in meta["exports"].items()}


def _build(built: Path) -> None:
    """Compile every ``aot`` kernel of :data:`AOT_MODULES` into ``built`` (made atomically: a
    folder renamed into place).  Imports numba, numba.pycc and a C toolchain."""
    import shutil
    import tempfile
    import warnings

    for name in AOT_MODULES:
        importlib.import_module(name)
        materialise(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numba.pycc is "pending deprecation"
        import numba.pycc.compiler as pycc_compiler
        from numba.pycc import CC
    import llvmlite.binding as ll
    from numba.core import codegen, compiler, config, cpu, types
    from numba.np.numpy_support import as_dtype

    kernels = [k for name in AOT_MODULES for k in _LAZY.get(name, []) if k.aot is not None]
    tmp = Path(tempfile.mkdtemp(prefix=f".build-{built.name}-", dir=built.parent))
    try:
        cc = CC(EXT_NAME)
        cc.output_dir = str(tmp)
        cc.verbose = False
        # what numba's JIT compiles for: the host CPU's name and features
        cc.target_cpu = config.CPU_NAME or ll.get_host_cpu_name()
        features = config.CPU_FEATURES if config.CPU_FEATURES is not None else codegen.get_host_cpu_features()
        options = {}
        exports = {}
        for k in kernels:
            cc.export(k.export_name, k.aot)(k.py_func)
            options[k.py_func] = dict(k.dispatcher.targetoptions)
        for entry in cc._export_entries:
            exports[entry.symbol] = [[a.ndim, as_dtype(a.dtype).str, a.layout] if isinstance(a, types.Array) else None
                                     for a in entry.signature.args]
            bad = [a for a in entry.signature.args if isinstance(a, types.Array) and a.layout != "C"]
            if bad:
                raise ValueError(f"{entry.symbol}: aot arrays must be C-contiguous, got {bad}")

        real_compile_extra = pycc_compiler.compile_extra
        real_features = codegen.AOTCPUCodegen._customize_tm_features

        def compile_extra(typingctx, targetctx, func, args, return_type, flags, locals, **kw):
            # the kernel's own njit options (fastmath, error_model, ...), parsed as the JIT does,
            # plus pycc's wrapper flags
            mine = compiler.Flags()
            cpu.CPUTargetOptions.parse_as_flags(mine, options[func])
            mine.no_compile = flags.no_compile
            mine.no_cpython_wrapper = flags.no_cpython_wrapper
            mine.no_cfunc_wrapper = flags.no_cfunc_wrapper
            mine.nrt = flags.nrt
            return real_compile_extra(typingctx, targetctx, func, args, return_type, mine, locals, **kw)

        pycc_compiler.compile_extra = compile_extra
        codegen.AOTCPUCodegen._customize_tm_features = lambda self: features
        try:
            cc.compile()
        finally:
            pycc_compiler.compile_extra = real_compile_extra
            codegen.AOTCPUCodegen._customize_tm_features = real_features
        (so,) = [p.name for p in tmp.iterdir() if p.name.startswith(EXT_NAME)]
        meta = {"file": so, "exports": exports, "cpu": cc.target_cpu, "features": features,
                "numba": numba_version()}
        (tmp / META).write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, built)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def numba_version() -> str:
    import numba

    return str(numba.__version__)
