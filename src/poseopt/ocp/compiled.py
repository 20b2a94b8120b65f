"""CasADi functions as compiled C code (``derivatives = "compiled"``, the default; used where a C compiler is found).

CasADi generates C source for a set of functions (``CodeGenerator``); the C compiler (``$CC``,
else ``cc``) builds it into a shared library, which CasADi loads (``casadi.external``).  The
library is kept in a cache folder (``$POSEOPT_CACHE``, else ``~/.cache/poseopt``), named by a
hash of the source, the compiler command and CasADi's version: a second run with the same
functions loads it without compiling.  The compiled functions give the same values as CasADi's
interpreter to the last bit (the same operations in the same order; no ``-ffast-math``, no
``-march``: no fused multiply-adds either).

Only small functions are compiled: one interval's derivatives (``ocp/structure.py``), a few
hundred kB of C each, about a second of ``-O1`` each.  (The whole expanded horizon is ~65 times
that: a 50 MB C file that gcc does not compile in minutes.)

Compiling is an optimisation, never a requirement: without a compiler, or if it fails, the
caller gets None and the reason, and the NLP is evaluated by CasADi's interpreter (slower, the
same values); the run's summary says which (``derivatives``).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

FLAGS = ("-O1", "-shared", "-fPIC")  # -O1: ~1.4 s for an interval's Hessian and Jacobian; -O2 twice that, no faster
COMPILE_TIMEOUT = 300.0  # [s] a compiler that takes longer is given up on (the interpreter then)


def cache_folder() -> Path:
    """Where compiled libraries are kept: ``$POSEOPT_CACHE``, else ``~/.cache/poseopt``."""
    folder = os.environ.get("POSEOPT_CACHE")
    return Path(folder) if folder else Path.home() / ".cache" / "poseopt"


def compiler() -> str | None:
    """The C compiler's command (``$CC``, else ``cc``, else ``gcc``), None if there is none."""
    for name in filter(None, (os.environ.get("CC"), "cc", "gcc")):
        if shutil.which(name):
            return name
    return None


def compile_functions(functions: list[ca.Function], name: str) -> tuple[list[ca.Function] | None, str]:
    """``functions`` compiled into one library (or its copy in the cache folder) and loaded (the
    same names, inputs and outputs), and "compiled"; or None and why not ("no C compiler found",
    the compiler's first error line, ...).  (Compiled now or earlier is not said: a result does
    not depend on it.)"""
    cc = compiler()
    if cc is None:
        return None, "no C compiler found (cc, gcc or $CC)"
    generator = ca.CodeGenerator(f"{name}.c")
    for fun in functions:
        generator.add(fun)
    source = generator.dump()
    digest = hashlib.sha256("\0".join([source, cc, *FLAGS, ca.__version__]).encode()).hexdigest()[:20]
    folder = cache_folder()
    library = folder / f"{name}-{digest}.so"
    if not library.exists():
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=folder) as work:
                c_file, built = Path(work) / f"{name}.c", Path(work) / library.name
                c_file.write_text(source)
                done = subprocess.run(
                    [cc, *FLAGS, str(c_file), "-o", str(built), "-lm"],
                    capture_output=True,
                    text=True,
                    timeout=COMPILE_TIMEOUT,
                )
                if done.returncode != 0 or not built.exists():
                    first = (done.stderr.strip().splitlines() or [f"exit code {done.returncode}"])[0]
                    return None, f"{cc} failed: {first}"
                os.replace(built, library)  # (atomic: a run beside this one sees the whole file or none)
        except (OSError, subprocess.SubprocessError) as err:
            return None, f"could not compile in {folder}: {err}"
    try:
        return [ca.external(fun.name(), str(library)) for fun in functions], "compiled"
    except RuntimeError as err:
        return None, f"could not load {library}: {str(err).splitlines()[0]}"
