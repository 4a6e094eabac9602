"""Compile the tri-plane kernels ahead of time: ``python -m ssomotion.occupancy.build_kernels``.

``make setup`` runs it. It compiles :mod:`ssomotion.occupancy.kernels`' two functions with
``numba.pycc`` (numba's ahead-of-time compiler, pending deprecation in numba but working)
into the C extension ``ssomotion/occupancy/_kernels_aot.*.so`` (for this machine's CPU, as
the JIT would) and writes the source's digest beside it, so that a later edit of
``kernels.py`` is noticed and the JIT kernels are used until the next build. Both files are written atomically; a failed build leaves
the previous ones (or none) and says why, and the library then compiles just in time.
Nothing is rebuilt when the digest already matches (``--force`` rebuilds).
"""

from __future__ import annotations

import argparse
import importlib.machinery
import shutil
import sys
import tempfile
import warnings
from pathlib import Path

from ssomotion.occupancy import kernels


def host_cpu() -> str:
    """LLVM's name of this machine's CPU (what numba's JIT compiles for)."""
    import llvmlite.binding as llvm

    return llvm.get_host_cpu_name()


def extension() -> Path | None:
    """The built extension module in the package folder, or None."""
    folder, _ = kernels.aot_paths()
    return next((p for s in importlib.machinery.EXTENSION_SUFFIXES for p in folder.glob(f"{kernels.AOT_MODULE}*{s}")), None)


def built() -> bool:
    """Whether an extension built from the current ``kernels.py`` is in place."""
    _, digest = kernels.aot_paths()
    return extension() is not None and digest.is_file() and digest.read_text().strip() == kernels.source_digest()


def build(force: bool = False) -> Path:
    """Compile the kernels into the package folder; returns the extension's path."""
    folder, digest_file = kernels.aot_paths()
    if built() and not force:
        return extension()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numba.pycc's pending-deprecation notice
        from numba.pycc import CC

    with tempfile.TemporaryDirectory(prefix="ssomotion-kernels-") as tmp:
        cc = CC(kernels.AOT_MODULE)
        cc.output_dir = tmp
        cc.verbose = False
        cc.target_cpu = host_cpu()  # built where it runs (make setup): this CPU's instructions, as the JIT's
        for name, signature in kernels.SIGNATURES.items():
            cc.export(name, signature)(getattr(kernels, name))
        cc.compile()
        made = [p for p in Path(tmp).iterdir() if p.name.startswith(kernels.AOT_MODULE)]
        if len(made) != 1:
            raise RuntimeError(f"numba.pycc wrote {[p.name for p in made]}, expected one extension module")
        target = folder / made[0].name
        partial = target.with_name(target.name + ".partial")
        shutil.copyfile(made[0], partial)
        partial.replace(target)
    digest_partial = digest_file.with_name(digest_file.name + ".partial")
    digest_partial.write_text(kernels.source_digest() + "\n")
    digest_partial.replace(digest_file)
    return target


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m ssomotion.occupancy.build_kernels", description=__doc__.splitlines()[0])
    p.add_argument("--force", action="store_true", help="rebuild even when the build is up to date")
    args = p.parse_args(argv)
    was = built()
    try:
        path = build(force=args.force)
    except Exception as e:  # no compiler, a numba without pycc: the JIT kernels still work
        print(f"build_kernels: ahead-of-time build failed ({type(e).__name__}: {e}); the tri-plane kernels "
              "will be compiled just in time (slower start-up)", file=sys.stderr)
        return 1
    print(f"build_kernels: {'up to date' if was and not args.force else 'built'} {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
