"""Pack, on this machine (where the package registry is reachable), what a GPU machine's image lacks
for lenssim's CUDA run, into ``.device/`` (ignored by git), small enough to travel with the
working tree (a device call carries 64 MiB in all).

    .venv/bin/python benchmarks/device/pack.py [--python 3.12]

The GPU machines here run Python 3.12 with numpy, scipy, OpenCV, Pillow, tifffile, rich, pytest,
pytest-xdist and hypothesis installed, and cannot reach a package index. This downloads the
x86-64 manylinux wheels of the rest, at the versions installed in ``.venv`` (so both machines
run the same code): mitsuba, drjit, OpenEXR, isal, trimesh, defusedxml, tomli-w, and jsonschema
(three test files import it). Mitsuba's wheel (63 MB) alone is over the limit, so it is
unpacked without the variants lenssim never selects (mono and polarized: lenssim renders
``{cuda,llvm}_ad_{rgb,spectral}`` and ``scalar_{rgb,spectral}``), its C++ headers and type stubs,
and stored as ``mitsuba.tar.xz`` (33 MB). The outside references the tests compare with
(pycolmap, rawpy, rayoptics, …) stay behind: those tests skip there.
``benchmarks/device/run.sh`` installs the lot on the GPU machine.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tarfile
import tempfile
import zipfile
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEST = ROOT / ".device"
#: distributions the GPU image lacks (jsonschema's own needs after it)
PACKAGES = (
    "mitsuba",
    "drjit",
    "OpenEXR",
    "isal",
    "trimesh",
    "defusedxml",
    "tomli_w",
    "jsonschema",
    "jsonschema-specifications",
    "referencing",
    "rpds-py",
)
#: Mitsuba variants lenssim can select (lenssim.rendering.engine); the others are left out of the pack
KEPT_VARIANTS = ("scalar_rgb", "scalar_spectral", "llvm_ad_rgb", "llvm_ad_spectral", "cuda_ad_rgb", "cuda_ad_spectral")
PLATFORMS = ("manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64")
LIMIT_BYTES = 60 * 2**20  # under the 64 MiB a call carries, the working tree beside it


def download(python: str, folder: Path) -> None:
    pins = [f"{name}=={metadata.version(name)}" for name in PACKAGES]
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "download",
        "-q",
        "--no-deps",
        "--only-binary=:all:",
        "--python-version",
        python,
        "--implementation",
        "cp",
        "-d",
        str(folder),
    ]
    for platform in PLATFORMS:
        cmd += ["--platform", platform]
    subprocess.run(cmd + pins, check=True)


def trim_mitsuba(wheel: Path, out: Path) -> None:
    """The wheel's files less unused variants, headers and stubs, as a .tar.xz to extract into
    a site folder; ``mitsuba/config.py``'s variant list names only the variants kept."""
    with tempfile.TemporaryDirectory() as tmp:
        with zipfile.ZipFile(wheel) as zf:
            zf.extractall(tmp)
        pkg = Path(tmp) / "mitsuba"
        for module in pkg.glob("*_ad_*.so"):
            if not module.name.startswith(KEPT_VARIANTS):
                module.unlink()
        for module in pkg.glob("scalar_*.so"):
            if not module.name.startswith(KEPT_VARIANTS):
                module.unlink()
        for folder in ("include", "cmake"):
            shutil.rmtree(pkg / folder, ignore_errors=True)
        for stub in pkg.rglob("*.pyi"):
            stub.unlink()
        config = pkg / "config.py"
        lines = [
            f"MI_VARIANTS = {list(KEPT_VARIANTS)!r}" if line.startswith("MI_VARIANTS") else line
            for line in config.read_text().splitlines()
        ]
        config.write_text("\n".join(lines) + "\n")
        with tarfile.open(out, "w:xz", preset=6) as tar:
            for entry in sorted(Path(tmp).iterdir()):
                tar.add(entry, arcname=entry.name)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python", default="3.12", help="the GPU machine's Python version")
    args = ap.parse_args(argv)
    shutil.rmtree(DEST, ignore_errors=True)
    wheels = DEST / "wheels"
    wheels.mkdir(parents=True)
    download(args.python, wheels)
    (mitsuba_wheel,) = wheels.glob("mitsuba-*.whl")
    trim_mitsuba(mitsuba_wheel, DEST / "mitsuba.tar.xz")
    mitsuba_wheel.unlink()
    total = sum(p.stat().st_size for p in DEST.rglob("*") if p.is_file())
    for p in sorted(DEST.rglob("*")):
        if p.is_file():
            print(f"{p.stat().st_size / 2**20:7.2f} MiB  {p.relative_to(ROOT)}")
    print(f"{total / 2**20:7.2f} MiB in all (a device call carries 64 MiB with the working tree)")
    return 0 if total <= LIMIT_BYTES else 1


if __name__ == "__main__":
    raise SystemExit(main())
