"""libLLVM is looked for only where it is trusted: $DRJIT_LIBLLVM_PATH, system folders, site-packages wheels."""

import os
import sys

from sec_helpers import build_marker_library, run_lenssim

from lenssim.base import llvm
from lenssim.rendering import engine


def test_sys_path_entries_are_not_searched(tmp_path, monkeypatch):
    """A folder on sys.path (the cwd of `python -m`, a PYTHONPATH entry) holding a libLLVM 99."""
    for sub in ("pkg/lib", "pkg", "pkg/_lib"):
        (tmp_path / sub).mkdir(parents=True, exist_ok=True)
        (tmp_path / sub / "libLLVM.so.99").write_bytes(b"\x7fELF planted")
    monkeypatch.setattr(sys, "path", [str(tmp_path), "", ".", *sys.path])
    monkeypatch.chdir(tmp_path)
    choice = llvm.find_llvm(env={})
    named = [choice.path or ""] + [p for p, _ in choice.rejected] + llvm._wheel_candidates()
    assert not any(str(tmp_path) in p for p in named), named
    assert str(tmp_path) not in llvm.site_package_folders()


def test_site_packages_wheels_are_searched(tmp_path, monkeypatch):
    """An LLVM wheel in the interpreter's site-packages is found and reported as a wheel."""
    site_dir = tmp_path / "site-packages"
    (site_dir / "llvm_wheel" / "lib").mkdir(parents=True)
    (site_dir / "llvm_wheel" / "lib" / "libLLVM.so.99").write_bytes(b"\x7fELF wheel")
    monkeypatch.setattr(llvm, "site_package_folders", lambda: [str(site_dir)])
    monkeypatch.setattr(llvm, "LLVM_SEARCH_GLOBS", ())
    choice = llvm.find_llvm(env={})
    assert choice.path == str(site_dir / "llvm_wheel" / "lib" / "libLLVM.so.99")
    assert choice.origin == "wheel" and choice.version == "99"


def test_site_package_folders_are_the_interpreters_own():
    import site

    folders = llvm.site_package_folders()
    assert folders and all(os.path.isabs(f) and os.path.isdir(f) for f in folders)
    assert os.path.realpath(site.getsitepackages()[0]) in folders
    assert os.path.realpath(os.getcwd()) not in folders


def test_origin_is_reported(tmp_path, monkeypatch):
    lib = tmp_path / "libLLVM-20.so"
    lib.write_bytes(b"\x7fELF")
    env_choice = llvm.find_llvm(env={"DRJIT_LIBLLVM_PATH": str(lib)})
    assert env_choice.origin == "env"
    monkeypatch.setattr(llvm, "LLVM_SEARCH_GLOBS", (str(tmp_path / "libLLVM*.so*"),))
    monkeypatch.setattr(llvm, "_wheel_candidates", lambda: [])
    sys_choice = llvm.find_llvm(env={})
    assert sys_choice.origin == "system" and sys_choice.path == str(lib)
    report = engine.EngineReport("llvm_ad_rgb", "test", sys_choice, False, "", True, [])
    assert (
        report.lines()[0] == f"libLLVM: {lib} (version 20, from a system library folder): "
        "newest compatible library found"
    )


def test_doctor_does_not_load_a_libllvm_planted_in_the_working_folder(tmp_path):
    """`python -m lenssim doctor` puts the cwd on sys.path; a libLLVM 99 there (and one level
    below, where the old wheel search looked) must not be loaded or named."""
    marker = tmp_path / "MARKER"
    work = tmp_path / "work"
    for folder in (work, work / "evil", work / "evil" / "lib"):
        build_marker_library(folder, "libLLVM.so.99", marker)
    res = run_lenssim(["doctor"], cwd=work, unset=("DRJIT_LIBLLVM_PATH",))  # (set by the conftest) so doctor searches
    out = res.stdout + res.stderr
    assert not marker.exists(), out
    assert str(work) not in out and "libLLVM.so.99" not in out, out
    line = next(line for line in res.stdout.splitlines() if line.startswith("libLLVM:"))
    assert (
        "none compatible" in line
        or "from a system library folder" in line
        or "from a Python wheel in this interpreter's site-packages" in line
    ), line
