"""C code of CasADi functions, compiled by gcc once and kept on disk (a cache shared by all solvers).

Each library is named after a hash of the serialized function, the compiler
flags and the CasADi version, so a changed model compiles anew.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca


def cache_dir() -> Path:
    """Where compiled interval functions are kept: $R3LIB_CACHE or ~/.cache/r3lib."""
    return Path(os.environ.get("R3LIB_CACHE", Path.home() / ".cache" / "r3lib"))


def compile_functions(funs: list[ca.Function], flags: tuple[str, ...] = ("-O2",)) -> list[ca.Function]:
    """The functions as C code compiled by gcc (CasADi code generator), cached on disk.

    Each library is named after a hash of the serialized function and the
    flags, so a changed model compiles anew; the compilations run in parallel.
    If no C compiler works, the functions are returned unchanged (CasADi's
    virtual machine evaluates the same expressions, only slower).
    """
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        return list(funs)
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        warnings.warn(f"no cache folder for compiled code ({err}), using CasADi's virtual machine")
        return list(funs)
    libs = [folder / f"{f.name()}_{_digest(f, flags)}.so" for f in funs]
    jobs = [_start_compile(compiler, f, lib, flags) for f, lib in zip(funs, libs) if not lib.exists()]
    if not all(_finish_compile(job) for job in jobs):
        return list(funs)
    return [ca.external(f.name(), str(lib)) for f, lib in zip(funs, libs)]


def _digest(fun: ca.Function, flags: tuple[str, ...]) -> str:
    text = fun.serialize() + " ".join(flags) + ca.__version__
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _start_compile(compiler: str, fun: ca.Function, lib: Path, flags: tuple[str, ...]):
    """Generate C for ``fun`` and start gcc on it; returns (process, temporary lib, lib)."""
    tmp = Path(tempfile.mkdtemp(prefix="r3lib_cg_"))
    gen = ca.CodeGenerator(f"{fun.name()}.c", {"with_header": False})
    gen.add(fun)
    gen.generate(str(tmp) + os.sep)
    out = tmp / lib.name
    cmd = [compiler, *flags, "-shared", "-fPIC", "-o", str(out), str(tmp / f"{fun.name()}.c")]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE), out, lib


def _finish_compile(job) -> bool:
    proc, out, lib = job
    _, err = proc.communicate()
    if proc.returncode != 0:
        warnings.warn(f"compiling {lib.name} failed, using CasADi's virtual machine: {err.decode()[:500]}")
        return False
    os.replace(out, lib)  # atomic: another process may compile the same library at the same time
    shutil.rmtree(out.parent, ignore_errors=True)
    return True
