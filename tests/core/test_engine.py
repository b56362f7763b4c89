"""libLLVM discovery and variant choice."""

import os

from lenssim.base import llvm
from lenssim.rendering import engine


def fake_libs(tmp_path, names):
    for n in names:
        (tmp_path / n).write_bytes(b"\x7fELF not really")
    return [str(tmp_path / "libLLVM*.so*")]


def test_rejects_llvm_15_and_prefers_newest(tmp_path, monkeypatch):
    monkeypatch.setattr(
        llvm, "LLVM_SEARCH_GLOBS", fake_libs(tmp_path, ["libLLVM-15.so.1", "libLLVM.so.19.1", "libLLVM-17.so"])
    )
    monkeypatch.setattr(llvm, "_wheel_candidates", lambda: [])
    choice = llvm.find_llvm(env={})
    assert choice.path.endswith("libLLVM.so.19.1") and choice.version.startswith("19")
    assert any("15" in why for _, why in choice.rejected)


def test_only_incompatible_llvm_found(tmp_path, monkeypatch):
    monkeypatch.setattr(llvm, "LLVM_SEARCH_GLOBS", fake_libs(tmp_path, ["libLLVM-15.so", "libLLVM-14.so.1"]))
    monkeypatch.setattr(llvm, "_wheel_candidates", lambda: [])
    choice = llvm.find_llvm(env={})
    assert choice.path is None and "libllvm19" in choice.reason
    assert len(choice.rejected) == 2


def test_env_pointing_at_llvm_15_is_rejected(tmp_path, monkeypatch):
    globs = fake_libs(tmp_path, ["libLLVM-15.so", "libLLVM-18.so"])
    monkeypatch.setattr(llvm, "LLVM_SEARCH_GLOBS", globs)
    monkeypatch.setattr(llvm, "_wheel_candidates", lambda: [])
    choice = llvm.find_llvm(env={"DRJIT_LIBLLVM_PATH": str(tmp_path / "libLLVM-15.so")})
    assert choice.path.endswith("libLLVM-18.so")
    assert choice.rejected[0][0].endswith("libLLVM-15.so")


def test_env_pointing_at_compatible_llvm_is_used(tmp_path, monkeypatch):
    fake_libs(tmp_path, ["libLLVM-20.so"])
    choice = llvm.find_llvm(env={"DRJIT_LIBLLVM_PATH": str(tmp_path / "libLLVM-20.so")})
    assert choice.path.endswith("libLLVM-20.so") and "DRJIT_LIBLLVM_PATH" in choice.reason


def test_this_machine_has_a_usable_variant():
    report = engine.probe()
    assert report.variant is not None, report.lines()
    assert os.environ["DRJIT_LIBLLVM_PATH"]
    if report.llvm.path:
        assert report.variant.startswith(("llvm", "cuda"))


def test_doctor_cli(capsys):
    from lenssim.cli import main

    assert main(["doctor"]) == 0
    out = capsys.readouterr().out
    assert "variant:" in out and "libLLVM" in out and "CUDA" in out
    assert "EXR codecs: zip" in out and "htj2k" in out  # OpenEXR >= 3.4, as pyproject requires
    assert "extras: opencv" in out
    assert main(["doctor", "--variant", "no_such_variant"]) == 1
