"""What a GPU machine with PyTorch and no network needs to run siamgrasp, packed within a limit.

What a run needs is measured, not read off the requirements: `--probe` runs the `tiny` preset
in a fresh interpreter and lists the distributions whose files it loaded (every imported
module's file and every shared library mapped into the process, matched to the
distributions' own file lists). That drops what the declared requirements bring and a run
never loads (rerun-sdk and matplotlib, only for recordings and figures; MuJoCo's studio;
torchcodec). From that set go those the target already has: `--have FILE`, the target's
`python3 -m pip list --format=freeze` (names; the target's own versions stay), or, without
it, a bare PyTorch environment (torch and what torch requires, as installed here).

Each remaining distribution is downloaded at this environment's version, the one the tests
ran with (`pip download --no-deps`, CPython 3.12 manylinux x86_64 wheels, into `--cache`),
and its wheel's size recorded. The wheels (deflate) do not fit 64 MiB beside the working
tree: PyAV alone, which LeRobot's dataset module imports, is 38 MiB of FFmpeg. So they are
installed into one folder here (`pip install --no-deps --target`: a wheel's install is the
same files on any x86-64 Linux) and packed as one xz tarball, `--bundle`, the one file to
carry; `benchmarks/bench_run_gpu.py` unpacks it there (Python's tarfile, no tools needed).

Writes the manifest (each wheel with its size, what was left out and why, the bundle's and
the tree's sizes against `--limit-mib`) to `--manifest`; exits 1, with the manifest written,
when the bundle and the tree do not fit.

    .venv/bin/python -m benchmarks.gpu_wheels [--have HAVE.txt] [--bundle .whl/site.tar.xz]
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement
from packaging.version import Version

from benchmarks.common import REPO, RESULTS

MIB = 1024 * 1024
# CPython 3.12 on x86-64 Linux: the tags a wheel for the target may carry.
PLATFORMS = (
    "manylinux_2_28_x86_64",
    "manylinux_2_27_x86_64",
    "manylinux_2_24_x86_64",
    "manylinux_2_17_x86_64",
    "manylinux2014_x86_64",
    "manylinux1_x86_64",
)
# Distributions of the environment itself, never carried.
TOOLING = ("pip", "setuptools", "wheel", "siamgrasp")


def canonical(name: str) -> str:
    """PEP 503's normalised name: `PyYAML` and `pyyaml`, `typing_extensions` and
    `typing-extensions` are one distribution."""
    return re.sub(r"[-_.]+", "-", name).lower()


def loaded_files() -> set[str]:
    """Every file this process has loaded: module sources and extensions, and mapped shared
    libraries (a C extension's own dependencies are loaded by the dynamic linker)."""
    files = {
        os.path.realpath(m.__file__)
        for m in list(sys.modules.values())
        if getattr(m, "__file__", None)
    }
    try:
        maps = Path("/proc/self/maps").read_text().splitlines()
    except OSError:
        maps = []
    for line in maps:
        path = line.split(maxsplit=5)[-1] if line.count(" ") >= 5 else ""
        if path.startswith("/"):
            files.add(os.path.realpath(path))
    return files


def distributions_of(files: set[str]) -> dict[str, str]:
    """{name: version} of the installed distributions that own any of `files`."""
    owners = {}
    for dist in metadata.distributions():
        recorded = dist.files or []
        if any(os.path.realpath(dist.locate_file(f)) in files for f in recorded):
            owners[canonical(dist.metadata["Name"])] = dist.version
    return owners


def probe() -> dict[str, str]:
    """Run the tiny preset here and return the distributions it loaded."""
    from benchmarks import bench_run_gpu
    from siamgrasp.pipeline.run import run
    from siamgrasp.pipeline.run_config import preset

    bench_run_gpu.import_runtime()  # what the GPU command itself imports after installing
    with tempfile.TemporaryDirectory() as tmp:
        run(Path(tmp) / "run", preset("tiny"), seed=0, log=lambda _line: None)
    return distributions_of(loaded_files())


def requirement_closure(roots: list[str]) -> set[str]:
    """The installed distributions `roots` need here, through their requirements and the
    extras each names (requirements for other systems, and unnamed extras, left out)."""
    seen: set[tuple[str, str]] = set()
    found: set[str] = set()
    stack = [(canonical(root), "") for root in roots]
    while stack:
        name, extra = stack.pop()
        if (name, extra) in seen:
            continue
        seen.add((name, extra))
        try:
            dist = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            continue
        found.add(name)
        for line in dist.requires or []:
            requirement = Requirement(line)
            if requirement.marker and not requirement.marker.evaluate({"extra": extra}):
                continue
            needed = canonical(requirement.name)
            stack += [(needed, "")] + [(needed, e) for e in requirement.extras]
    return found


def read_have(path: Path | None) -> tuple[set[str], str]:
    """The target's distributions: a `pip list --format=freeze` file, or a bare torch one."""
    if path is None:
        return requirement_closure(["torch"]), "bare PyTorch environment (torch and its needs)"
    names = set()
    for line in path.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            names.add(canonical(re.split(r"[\s=<>@]", line, maxsplit=1)[0]))
    return names, f"the target's list ({path.name}, {len(names)} distributions)"


def plan(needed: dict[str, str], have: set[str]) -> tuple[dict[str, str], dict[str, str]]:
    """(what to carry {name: version}, what not and why {name: reason})."""
    carry, left = {}, {}
    for name, version in sorted(needed.items()):
        if name in TOOLING:
            left[name] = "the environment's own tooling (or this project)"
        elif name in have:
            left[name] = "on the target already"
        else:
            carry[name] = version
    return carry, left


def never_loaded(needed: dict[str, str]) -> list[str]:
    """Distributions the project's requirements bring here that a run never loads."""
    declared = requirement_closure(["siamgrasp"]) - {"siamgrasp"}
    return sorted(declared - set(needed))


def download(name: str, version: str, out: Path) -> Path:
    """The wheel of `name==version` for the target, into `out` (one already there is kept)."""
    command = [sys.executable, "-m", "pip", "download", "--no-deps", "--only-binary=:all:"]
    command += ["--python-version", "3.12", "--implementation", "cp", "-d", str(out), "-q"]
    for platform in PLATFORMS:
        command += ["--platform", platform]
    subprocess.run([*command, f"{name}=={version}"], check=True)
    found = [w for w in out.glob("*.whl") if wheel_name(w) == (canonical(name), Version(version))]
    if len(found) != 1:
        raise SystemExit(f"gpu_wheels: expected one wheel of {name}=={version} in {out}")
    return found[0]


def wheel_name(wheel: Path) -> tuple[str, Version]:
    """(distribution, version) a wheel's file name gives (PEP 427)."""
    name, version = wheel.name.split("-")[:2]
    return canonical(name), Version(version)


def tree_bytes() -> int:
    """Bytes of git's tracked files: the working tree that travels with the wheels."""
    listed = subprocess.run(
        ["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True
    ).stdout.split(b"\0")
    paths = [REPO / p.decode() for p in listed if p]
    return sum(p.stat().st_size for p in paths if p.is_file())


def pack(wheels: list[Path], bundle: Path) -> int:
    """Install `wheels` into a fresh folder and pack it as the xz tarball `bundle`; bytes."""
    with tempfile.TemporaryDirectory() as tmp:
        site = Path(tmp) / "site"
        command = [sys.executable, "-m", "pip", "install", "-q", "--no-index", "--no-deps"]
        command += ["--no-compile", "--target", str(site), *map(str, wheels)]
        subprocess.run(command, check=True)
        shutil.rmtree(site / "bin", ignore_errors=True)  # console scripts: this machine's paths
        bundle.parent.mkdir(parents=True, exist_ok=True)
        partial = bundle.with_suffix(".partial")
        with tarfile.open(partial, "w:xz", preset=9) as tar:
            for path in sorted(site.iterdir()):
                tar.add(path, arcname=path.name)
        partial.replace(bundle)  # nothing half-written under the bundle's name
    return bundle.stat().st_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--probe", action="store_true", help="print what a tiny run loads")
    parser.add_argument("--have", type=Path, help="the target's pip list --format=freeze")
    parser.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "gpu_wheels")
    parser.add_argument("--bundle", type=Path, default=REPO / ".whl" / "site.tar.xz")
    parser.add_argument("--manifest", type=Path, default=RESULTS / "gpu_wheels.json")
    parser.add_argument("--limit-mib", type=float, default=64.0)
    parser.add_argument(
        "--no-pack", action="store_true", help="only the wheels' sizes (they must fit as they are)"
    )
    args = parser.parse_args()
    if args.probe:
        print(json.dumps(probe()))
        return
    if args.have is not None and not args.have.is_file():
        parser.exit(2, f"gpu_wheels: --have {args.have} is not a file\n")
    probed = subprocess.run(
        [sys.executable, "-m", "benchmarks.gpu_wheels", "--probe"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    )
    needed = json.loads(probed.stdout.strip().splitlines()[-1])
    have, have_what = read_have(args.have)
    carry, left = plan(needed, have)
    args.cache.mkdir(parents=True, exist_ok=True)
    wheels = {name: download(name, version, args.cache) for name, version in carry.items()}
    bundle = None if args.no_pack else pack(list(wheels.values()), args.bundle)
    record = manifest(wheels, bundle, tree_bytes(), args.limit_mib)
    record |= {
        "target": have_what,
        "bundle": None if args.no_pack else _shown(args.bundle),
        "loaded_by_a_run_not_carried": left,
        "required_but_never_loaded": never_loaded(needed),
    }
    args.manifest.write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps({k: record[k] for k in ("target", "wheels_mib", "bundle_mib", "fits")}))
    if not record["fits"]:
        raise SystemExit(
            f"gpu_wheels: {record['total_mib']} MiB with the tree ({record['tree_mib']} MiB) "
            f"exceed {args.limit_mib} MiB; see {args.manifest}"
        )


def _shown(path: Path) -> str:
    return str(path.relative_to(REPO) if path.is_relative_to(REPO) else path)


def manifest(wheels: dict[str, Path], bundle: int | None, tree: int, limit_mib: float) -> dict:
    """Sizes: each wheel, their sum, the bundle, the tree, and whether bundle + tree fit
    (without a bundle, the wheels as they are)."""
    sizes = {name: wheel.stat().st_size for name, wheel in wheels.items()}
    carried = sum(sizes.values()) if bundle is None else bundle
    return {
        "limit_mib": limit_mib,
        "wheels": {
            name: {"wheel": wheel.name, "mib": round(sizes[name] / MIB, 2)}
            for name, wheel in sorted(wheels.items(), key=lambda item: -sizes[item[0]])
        },
        "wheels_mib": round(sum(sizes.values()) / MIB, 2),
        "bundle_mib": None if bundle is None else round(bundle / MIB, 2),
        "tree_mib": round(tree / MIB, 2),
        "total_mib": round((carried + tree) / MIB, 2),
        "fits": carried + tree <= limit_mib * MIB,
    }


if __name__ == "__main__":
    main()
