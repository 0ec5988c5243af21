"""The GPU machine's bundle: what a run loads, what the target lacks, packing and unpacking.

Offline: the wheel packed here is built in the test (a real wheel, installed by pip), so no
index is asked; the command's CUDA part is in test_bench_run_gpu.py."""

import base64
import hashlib
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from benchmarks import bench_run_gpu, gpu_wheels


def test_names_are_compared_as_pep_503_normalises_them():
    assert gpu_wheels.canonical("PyYAML") == gpu_wheels.canonical("pyyaml") == "pyyaml"
    assert gpu_wheels.canonical("typing_extensions") == "typing-extensions"
    assert gpu_wheels.canonical("mujoco.core") == "mujoco-core"


def test_a_loaded_file_names_the_distribution_that_installed_it():
    owners = gpu_wheels.distributions_of({str(Path(np.__file__).resolve())})
    assert owners == {"numpy": np.__version__}
    assert gpu_wheels.distributions_of({"/no/such/file.py"}) == {}


def test_this_process_has_loaded_numpy_and_torch():
    import torch  # noqa: F401

    loaded = gpu_wheels.distributions_of(gpu_wheels.loaded_files())
    assert {"numpy", "torch"} <= set(loaded)


def test_the_target_is_its_pip_list_or_a_bare_torch_environment(tmp_path):
    listed = tmp_path / "have.txt"
    listed.write_text("# the target\nNumPy==2.5.2\ntyping_extensions==4.1\nfoo @ file:///x\n\n")
    names, said = gpu_wheels.read_have(listed)
    assert names == {"numpy", "typing-extensions", "foo"}
    assert "3 distributions" in said
    bare, said = gpu_wheels.read_have(None)
    assert {"torch", "filelock", "sympy"} <= bare  # torch and what it requires
    assert "numpy" not in bare and "lerobot" not in bare
    assert "bare" in said


def test_the_plan_carries_what_a_run_loads_and_the_target_lacks():
    needed = {"numpy": "2.2.6", "mujoco": "4.2.0", "siamgrasp": "0.1.0", "pip": "26"}
    carry, left = gpu_wheels.plan(needed, have={"numpy"})
    assert carry == {"mujoco": "4.2.0"}
    assert left["numpy"] == "on the target already"
    assert set(left) == {"numpy", "siamgrasp", "pip"}


def test_what_the_requirements_bring_and_no_run_loads_is_named():
    unused = gpu_wheels.never_loaded({"numpy": "2", "torch": "2"})
    assert "rerun-sdk" in unused  # the recordings' viewer: the project's, never a run's
    assert "numpy" not in unused and "torch" not in unused


def _wheel(folder: Path, name: str, version: str, module: str) -> Path:
    """A minimal pure-Python wheel holding one module (PEP 427 layout, RECORD hashed)."""
    info = f"{name}-{version}.dist-info"
    files = {
        f"{name}_mod.py": module,
        f"{info}/METADATA": f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n",
        f"{info}/WHEEL": "Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\n"
        "Tag: py3-none-any\n",
    }
    record = []
    for path, text in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(text.encode()).digest()).rstrip(b"=")
        record.append(f"{path},sha256={digest.decode()},{len(text.encode())}")
    record.append(f"{info}/RECORD,,")
    wheel = folder / f"{name}-{version}-py3-none-any.whl"
    with zipfile.ZipFile(wheel, "w") as archive:
        for path, text in files.items():
            archive.writestr(path, text)
        archive.writestr(f"{info}/RECORD", "\n".join(record) + "\n")
    return wheel


def test_a_packed_bundle_unpacks_and_imports_on_the_other_side(tmp_path, monkeypatch):
    wheel = _wheel(tmp_path, "bundled_probe", "1.2", "ANSWER = 42\n")
    bundle = tmp_path / "out" / "site.tar.xz"
    size = gpu_wheels.pack([wheel], bundle)
    assert size == bundle.stat().st_size > 0
    assert not bundle.with_suffix(".partial").exists()
    monkeypatch.setattr(sys, "path", list(sys.path))
    site = tmp_path / "site"
    assert bench_run_gpu.unpack(bundle, site) is True
    assert sys.path[-1] == str(site)  # last: the target's own packages come first
    assert bench_run_gpu.unpack(bundle, site) is False  # unpacked once
    monkeypatch.delitem(sys.modules, "bundled_probe_mod", raising=False)
    import bundled_probe_mod

    assert bundled_probe_mod.ANSWER == 42
    assert (site / "bundled_probe-1.2.dist-info" / "METADATA").is_file()


def test_the_manifest_says_whether_bundle_and_tree_fit(tmp_path):
    wheel = tmp_path / "a-1-py3-none-any.whl"
    wheel.write_bytes(b"x" * 1000)
    fits = gpu_wheels.manifest({"a": wheel}, bundle=3 * 2**20, tree=2**20, limit_mib=5)
    assert fits["fits"] and fits["total_mib"] == 4.0
    assert fits["wheels"]["a"]["wheel"] == wheel.name
    over = gpu_wheels.manifest({"a": wheel}, bundle=5 * 2**20, tree=2**20, limit_mib=5)
    assert not over["fits"]


def test_the_gpu_command_refuses_bad_input_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["bench_run_gpu", "--detectors", "small,resnet"])
    with pytest.raises(SystemExit) as done:
        bench_run_gpu.main()
    assert done.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1
    missing = tmp_path / "none.tar.xz"
    monkeypatch.setattr(sys, "argv", ["bench_run_gpu", "--bundle", str(missing)])
    with pytest.raises(SystemExit) as done:
        bench_run_gpu.main()
    assert done.value.code == 2
    assert "is not a file" in capsys.readouterr().err
