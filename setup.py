"""Build of the compiled KED time loop (`ked_method/time_loop.pyx`), ahead of time at install.

Everything else about the package is in pyproject.toml. The flags keep the arithmetic IEEE-exact
(no fused multiply-add contraction, no fast-math), so the results do not depend on the machine's
instruction set beyond the C library's cos and sin. The source's digest is compiled in, so that
a stale build is refused rather than run (`ked_method.kernel.check_build`).
"""
import hashlib
from pathlib import Path

from Cython.Build import cythonize
from setuptools import Extension, setup

SOURCE = "ked_method/time_loop.pyx"
DIGEST = hashlib.sha256((Path(__file__).parent / SOURCE).read_bytes()).hexdigest()

setup(ext_modules=cythonize(
    [Extension("ked_method.time_loop", [SOURCE],
               define_macros=[("TIME_LOOP_SOURCE_DIGEST", f'"{DIGEST}"')],
               extra_compile_args=["-O2", "-ffp-contract=off", "-fno-fast-math"])],
    compiler_directives={"language_level": 3}, quiet=True))
