"""The release zip carries scipy, numba and llvmlite: it installs and works in a Blender whose Python has
none of them, and the chain's substeps run compiled there.

A desktop Blender ships numpy but not scipy or numba, while this suite's own environment has them
installed, so the check runs in a second virtual environment with only ``bpy`` and numpy, at the same
versions as the running interpreter (bpy 5.0.1 + numpy 1.26.4, or bpy 4.2.x + numpy 1.24.3 under
``.venv-42``). The zip is built by ``scripts/build_packages.py`` for linux-x64; the wheel downloads are
cached in ``wheels/``.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
import textwrap
import tomllib
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("bpy")

from tests.blender.ext_tools import MODULE, ROOT  # noqa: E402

SCRIPT = ROOT / "scripts" / "build_packages.py"
BPY_VERSION = importlib.metadata.version("bpy")
NUMPY_VERSION = importlib.metadata.version("numpy")
# One environment per Blender version, so the 5.0 and 4.2 runs never rebuild each other's (.venv-* is ignored).
STOCK_VENV = ROOT / f".venv-stock-bpy{BPY_VERSION}"
BUNDLED = ("scipy", "numba", "llvmlite")  # what the zip must bring, and the stock environment must lack


sys.path.insert(0, str(SCRIPT.parent))  # the build script, for its constants: imported, never loaded by path
import build_packages  # noqa: E402

slow = pytest.mark.slow  # the tests that wait on the zip's build or on a bake in a new Blender


def _run(command: list, timeout: float, **kwargs) -> subprocess.CompletedProcess:
    try:
        return subprocess.run([str(c) for c in command], capture_output=True, text=True, timeout=timeout, **kwargs)
    except subprocess.TimeoutExpired as error:
        pytest.fail(f"timed out after {timeout:.0f} s: {' '.join(map(str, command))}\n{error.stdout}{error.stderr}")


def _skip_if_offline(proc: subprocess.CompletedProcess, what: str) -> None:
    output = proc.stdout + proc.stderr
    if proc.returncode != 0 and build_packages.NETWORK_ERROR.search(output):
        pytest.skip(f"PyPI unreachable, cannot {what}: {output.strip().splitlines()[-1]}")


def _venv_versions(python: Path) -> tuple[str, str] | None:
    if not python.exists():
        return None
    proc = _run([python, "-I", "-c", "import importlib.metadata as m; print(m.version('bpy'), m.version('numpy'))"], 60)
    return tuple(proc.stdout.split()) if proc.returncode == 0 else None


@pytest.fixture(scope="session")
def stock_python() -> Path:
    """A venv with this run's bpy and numpy and no scipy, numba or llvmlite: what a desktop Blender's
    Python offers.

    Built once (pip's cache makes a rebuild take seconds) and reused while its stamp matches.
    """
    python = STOCK_VENV / "bin" / "python"
    stamp = STOCK_VENV / f".stamp-bpy{BPY_VERSION}-numpy{NUMPY_VERSION}"
    if not (stamp.exists() and _venv_versions(python) == (BPY_VERSION, NUMPY_VERSION)):
        shutil.rmtree(STOCK_VENV, ignore_errors=True)
        proc = _run([sys.executable, "-m", "venv", "--without-pip", STOCK_VENV], 120)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        install = [sys.executable, "-m", "pip", "--python", python, "install", "--disable-pip-version-check"]
        options = ["--only-binary=:all:", "--timeout", "60", "--retries", "2", "--resume-retries", "20"]
        proc = _run([*install, *options, f"bpy=={BPY_VERSION}", f"numpy=={NUMPY_VERSION}"], 900)
        _skip_if_offline(proc, f"install bpy {BPY_VERSION}")
        assert proc.returncode == 0, proc.stdout + proc.stderr
        stamp.touch()
    assert _venv_versions(python) == (BPY_VERSION, NUMPY_VERSION)
    return python


@pytest.fixture(scope="module")
def linux_zip(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("release")
    command = [sys.executable, SCRIPT, "--out", out, "--wheels-dir", ROOT / "wheels", "--platforms", "linux-x64"]
    proc = _run(command, 900)
    if proc.returncode == build_packages.EXIT_NETWORK:
        pytest.skip(f"PyPI unreachable, cannot download the wheels: {proc.stderr.strip()}")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    zips = sorted(out.glob("*.zip"))
    assert [z.name for z in zips] == [f"flail_strike-{manifest()['version']}-linux_x64.zip"], proc.stdout
    assert str(zips[0]) in proc.stdout  # the script reports what it made
    return zips[0]


def manifest() -> dict:
    return tomllib.loads((ROOT / "blender_manifest.toml").read_text(encoding="utf-8"))


MARK = "FLAIL_PROBE_RESULT="  # the probe's report line
# Runs inside the stock venv: argv = zip, module, report marker.
PROBE = textwrap.dedent(
    """
    import importlib, json, sys, traceback
    import bpy, addon_utils, numpy

    zip_path, module, MARK = sys.argv[1:4]
    report = {"errors": {}}

    def step(name, fn):
        try:
            report[name] = fn()
        except Exception:
            report[name] = None
            report["errors"][name] = traceback.format_exc()

    def before():
        import importlib.util
        return {name: importlib.util.find_spec(name) is None for name in ("scipy", "numba", "llvmlite")}

    step("missing_before", before)
    step("install", lambda: sorted(bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True)))
    report["enabled"] = addon_utils.check(module)[1]

    def scipy_after():
        import scipy, scipy.linalg
        from scipy.linalg import _flapack
        a = numpy.array([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]])
        b = numpy.array([1.0, 2.0, 3.0])
        return {"version": scipy.__version__, "file": scipy.__file__, "flapack": _flapack.__file__,
                "solve_error": float(abs(scipy.linalg.solve(a, b) - numpy.linalg.solve(a, b)).max())}

    step("scipy", scipy_after)

    def numba_after():
        import importlib
        import llvmlite, numba, numba._helperlib
        from numba.core.registry import CPUDispatcher
        kernel = importlib.import_module(module + ".solvers.chain.compiled").KERNEL
        return {"version": numba.__version__, "file": numba.__file__, "helperlib": numba._helperlib.__file__,
                "llvmlite_version": llvmlite.__version__, "llvmlite_file": llvmlite.__file__,
                "kernel": type(kernel).__module__ + "." + type(kernel).__name__,
                "dispatcher": isinstance(kernel, CPUDispatcher)}

    step("numba", numba_after)
    report["numpy"] = {"version": numpy.__version__, "file": numpy.__file__}

    def round_trip():
        import importlib
        rig = importlib.import_module(module + ".solvers.rig")
        fighter_rig = importlib.import_module(module + ".solvers.scene.fighter_rig")
        r = fighter_rig.fighter_rig()
        q = numpy.random.default_rng(7).normal(size=(6, r.bone_count, 4))
        q /= numpy.linalg.norm(q, axis=-1, keepdims=True)
        q = numpy.where(q[..., :1] < 0, -q, q)
        back = rig.local_quats_from_world(r, rig.forward_kinematics(r, q).rotations)
        return {"bones": r.bone_count, "max_error": float(abs(back - q).max()),
                "rotation_module": sys.modules["scipy.spatial.transform._rotation"].__file__}

    step("round_trip", round_trip)
    step("add_fighter", lambda: sorted(bpy.ops.flail.add_fighter()))
    armature = bpy.context.view_layer.objects.active
    report["active"] = armature.type if armature else None

    def bake():
        if "bake_strike" not in dir(bpy.ops.flail):
            return None  # the operator is not part of this build yet
        result = sorted(bpy.ops.flail.bake_strike())
        data = armature.animation_data
        kernel = importlib.import_module(module + ".solvers.chain.compiled").KERNEL
        return {"result": result, "action": data.action.name if data and data.action else None,
                "kernel_signatures": len(getattr(kernel, "signatures", ()))}

    step("bake", bake)
    # Disable before exit: a process that exits with add-on classes registered crashes on Blender 4.2.
    bpy.ops.preferences.addon_disable(module=module)
    sys.stdout.flush()  # Blender's own messages may leave a line open; start the report on a fresh one
    print("\\n" + MARK + json.dumps(report), flush=True)
    """
)


@pytest.fixture(scope="module")
def report(stock_python, linux_zip, tmp_path_factory) -> dict:
    user = tmp_path_factory.mktemp("stock-user")
    # FLAIL_CHAIN_KERNEL=numpy would leave the kernel uncompiled whatever the zip brings.
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "FLAIL_", "NUMBA_"))}
    env["BLENDER_USER_RESOURCES"] = str(user)
    proc = _run([stock_python, "-I", "-c", PROBE, linux_zip, MODULE, MARK], 300, env=env)
    lines = [line for line in proc.stdout.splitlines() if line.startswith(MARK)]
    assert lines, f"exit {proc.returncode}\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    result = json.loads(lines[-1][len(MARK) :])
    result["user"] = str(user.resolve())
    return result


def errors(report: dict) -> str:
    """The probe's tracebacks as plain text, so a failure shows its cause in full."""
    return "\n".join(f"[{step}]\n{text}" for step, text in report["errors"].items()) or "no errors recorded"


def _under(path: str, folder: Path | str) -> bool:
    return Path(path).resolve().is_relative_to(Path(folder).resolve())


def _fake_wheel(folder: Path, name: str, version: str, *requires: str) -> Path:
    wheel = folder / f"{name}-{version}-cp311-cp311-manylinux_2_17_x86_64.whl"
    with zipfile.ZipFile(wheel, "w") as archive:
        lines = [f"Requires-Dist: {r}" for r in requires]
        archive.writestr(f"{name}-{version}.dist-info/METADATA", "\n".join(["Name: " + name, *lines, ""]))
    return wheel


def test_the_pins_are_the_requirements_files():
    for file in build_packages.REQUIREMENTS:
        pins = build_packages.requirement_pins(ROOT / file)
        assert {name: pins.get(name) for name in BUNDLED} == build_packages.BUNDLED, file
    build_packages.check_pins()  # what the script checks before it builds


def test_the_pin_check_names_a_requirements_file_that_differs(tmp_path):
    for file in build_packages.REQUIREMENTS:
        text = (ROOT / file).read_text(encoding="utf-8")
        (tmp_path / file).write_text(text.replace("numba==0.62.1", "numba==0.61.2"), encoding="utf-8")
    with pytest.raises(build_packages.BuildError, match=r"requirements\.txt pins numba==0\.61\.2"):
        build_packages.check_pins(tmp_path)


def test_version_specifiers():
    satisfies = build_packages.satisfies
    assert satisfies("1.24.3", "<2.3,>=1.23.5") and satisfies("1.26.4", "<2.3,>=1.23.5")
    assert not satisfies("2.3.0", "<2.3,>=1.23.5")
    assert not satisfies("1.24.3", ">=1.25.2,<2.6")  # scipy 1.16's floor: too new for Blender 4.2
    assert satisfies("0.45.1", "<0.46,>=0.45.0dev0")  # numba 0.62.1's llvmlite
    assert not satisfies("0.44.0", "<0.46,>=0.45.0dev0") and not satisfies("0.46.0", "<0.46.0rc1,>=0.45")
    for unchecked in ("~=1.2", ">1.2.dev0", "<=1.2rc1", "==1.*"):
        with pytest.raises(build_packages.BuildError, match="cannot check"):
            satisfies("1.2.0", unchecked)


def test_the_requirement_check_holds_each_wheel_to_blender_and_the_bundle(tmp_path):
    check = build_packages.check_requirements
    pins = {"scipy": "1.16.3", "numba": "0.62.1", "llvmlite": "0.45.1"}
    scipy = _fake_wheel(tmp_path, "scipy", "1.16.3", "numpy<2.6,>=1.25.2", 'pytest; extra == "test"')
    numba = _fake_wheel(tmp_path, "numba", "0.62.1", "llvmlite<0.46,>=0.45.0dev0", "numpy<2.4,>=1.22")
    llvmlite = _fake_wheel(tmp_path, "llvmlite", "0.45.1")
    with pytest.raises(build_packages.BuildError, match=r"scipy 1\.16\.3 requires numpy<2\.6,>=1\.25\.2, which "):
        check({"linux-x64": {"scipy": scipy, "numba": numba, "llvmlite": llvmlite}}, pins)
    with pytest.raises(build_packages.BuildError, match=r"excludes Blender 4\.2 \(numpy 1\.24\.3\)"):
        check({"linux-x64": {"scipy": scipy}}, {"scipy": "1.16.3"})
    with pytest.raises(build_packages.BuildError, match=r"but the zips bundle llvmlite 0\.44\.0"):
        check({"linux-x64": {"numba": numba, "llvmlite": llvmlite}}, {"numba": "0.62.1", "llvmlite": "0.44.0"})
    with pytest.raises(build_packages.BuildError, match=r"requires llvmlite<0\.46,>=0\.45\.0dev0, which neither"):
        check({"linux-x64": {"numba": numba}}, {"numba": "0.62.1"})
    needs = check({"linux-x64": {"numba": numba, "llvmlite": llvmlite}}, {"numba": "0.62.1", "llvmlite": "0.45.1"})
    assert needs == {"numba": {"llvmlite": "<0.46,>=0.45.0dev0", "numpy": "<2.4,>=1.22"}, "llvmlite": {}}


def test_each_platform_takes_its_own_wheel_of_each_package():
    matches = build_packages.wheel_matches
    assert matches("numba-0.62.1-cp311-cp311-macosx_10_15_x86_64.whl", "numba", "0.62.1", "macos-x64")
    assert matches("scipy-1.14.1-cp311-cp311-macosx_10_13_x86_64.whl", "scipy", "1.14.1", "macos-x64")
    assert matches("llvmlite-0.45.1-cp311-cp311-macosx_11_0_arm64.whl", "llvmlite", "0.45.1", "macos-arm64")
    assert matches("scipy-1.14.1-cp311-cp311-macosx_12_0_arm64.whl", "scipy", "1.14.1", "macos-arm64")
    linux = "numba-0.62.1-cp311-cp311-manylinux2014_x86_64.manylinux_2_17_x86_64.whl"
    assert matches(linux, "numba", "0.62.1", "linux-x64")
    assert not matches(linux, "numba", "0.62.1", "macos-x64") and not matches(linux, "scipy", "0.62.1", "linux-x64")
    assert not matches("scipy-1.14.1-cp311-cp311-macosx_14_0_arm64.whl", "scipy", "1.14.1", "macos-arm64")
    assert not matches("numba-0.62.1-cp312-cp312-win_amd64.whl", "numba", "0.62.1", "windows-x64")


def test_staged_manifest_adds_wheels_and_platforms_and_keeps_the_rest():
    text = (ROOT / "blender_manifest.toml").read_text(encoding="utf-8")
    staged = build_packages.staged_manifest(text, ["./wheels/a.whl", "./wheels/b.whl"], ["linux-x64", "macos-x64"])
    parsed = tomllib.loads(staged)
    assert parsed.pop("wheels") == ["./wheels/a.whl", "./wheels/b.whl"]
    assert parsed.pop("platforms") == ["linux-x64", "macos-x64"]
    assert parsed == manifest()
    with pytest.raises(build_packages.BuildError, match="wheel-less"):
        build_packages.staged_manifest(staged, ["./wheels/a.whl"], ["linux-x64"])


def test_check_zip_wants_exactly_its_own_wheels(tmp_path):
    names = {
        name: f"{name}-{version}-cp311-cp311-manylinux_2_17_x86_64.whl"
        for name, version in build_packages.BUNDLED.items()
    }
    wheels = {name: tmp_path / file for name, file in names.items()}
    cases = {
        "exact": list(names.values()),
        "short": [names["scipy"], names["numba"]],
        "extra": [*names.values(), "llvmlite-0.45.1-cp311-cp311-win_amd64.whl"],
    }
    for case, held in cases.items():
        path = tmp_path / f"{case}.zip"
        with zipfile.ZipFile(path, "w") as archive:
            for file in held:
                archive.writestr(f"wheels/{file}", b"")
        if case == "exact":
            build_packages.check_zip(path, wheels)
        else:
            with pytest.raises(build_packages.BuildError, match="expected exactly"):
                build_packages.check_zip(path, wheels)


@slow
def test_zip_carries_exactly_the_linux_wheels(linux_zip):
    with zipfile.ZipFile(linux_zip) as archive:
        wheels = sorted(n for n in archive.namelist() if n.endswith(".whl"))
        packaged = tomllib.loads(archive.read("blender_manifest.toml").decode())
    pins = build_packages.BUNDLED
    linux = {
        "scipy": "manylinux_2_17_x86_64.manylinux2014_x86_64",
        "numba": "manylinux2014_x86_64.manylinux_2_17_x86_64",
        "llvmlite": "manylinux2014_x86_64.manylinux_2_17_x86_64",
    }
    expected = sorted(f"wheels/{name}-{pins[name]}-cp311-cp311-{tags}.whl" for name, tags in linux.items())
    assert wheels == expected
    assert sorted(packaged["wheels"]) == ["./" + e for e in expected]
    assert packaged["build"]["generated"]["platforms"] == ["linux-x64"]
    # The committed manifest stays wheel-less, so the development build needs no download.
    assert "wheels" not in manifest() and "platforms" not in manifest()


@slow
def test_the_environment_has_this_blender_and_none_of_the_bundled_packages(stock_python):
    assert _venv_versions(stock_python) == (BPY_VERSION, NUMPY_VERSION)
    for name in BUNDLED:
        proc = _run([stock_python, "-I", "-c", f"import {name}"], 60)
        assert proc.returncode != 0 and f"No module named '{name}'" in proc.stderr, proc.stderr


@slow
def test_scipy_imports_from_the_extensions_site_packages(report):
    assert report["missing_before"] == dict.fromkeys(BUNDLED, True), errors(report)
    assert report["install"] == ["FINISHED"], errors(report)
    scipy_info = report["scipy"]
    assert scipy_info is not None, errors(report)
    assert scipy_info["version"] == build_packages.BUNDLED["scipy"]
    site = Path(report["user"]) / "extensions" / ".local"
    assert _under(scipy_info["file"], site), scipy_info["file"]
    assert _under(scipy_info["flapack"], site), scipy_info["flapack"]
    assert not _under(scipy_info["file"], STOCK_VENV)
    assert scipy_info["solve_error"] < 1e-12
    # numpy stays Blender's own: the wheels bring scipy, numba and llvmlite only.
    assert report["numpy"]["version"] == NUMPY_VERSION
    assert _under(report["numpy"]["file"], STOCK_VENV)


@slow
def test_numba_imports_from_the_extensions_site_packages_and_compiles_the_chain(report):
    assert report["install"] == ["FINISHED"], errors(report)
    info = report["numba"]
    assert info is not None, errors(report)
    assert info["version"] == build_packages.BUNDLED["numba"]
    assert info["llvmlite_version"] == build_packages.BUNDLED["llvmlite"]
    site = Path(report["user"]) / "extensions" / ".local"
    for key in ("file", "helperlib", "llvmlite_file"):
        assert _under(info[key], site), info[key]
    # The installed extension's kernel is numba's, not None (the numpy loop alone).
    assert info["dispatcher"], info["kernel"]
    assert info["kernel"] == "numba.core.registry.CPUDispatcher"


@slow
def test_the_addon_works_on_the_bundled_scipy(report):
    assert report["install"] == ["FINISHED"] and report["enabled"], errors(report)
    assert report["add_fighter"] == ["FINISHED"], errors(report)
    assert report["active"] == "ARMATURE"
    trip = report["round_trip"]
    assert trip is not None, errors(report)
    assert trip["bones"] > 20 and trip["max_error"] < 1e-9
    assert _under(trip["rotation_module"], Path(report["user"]) / "extensions" / ".local")


@slow
def test_bake_strike_on_the_bundled_wheels(report):
    if report["bake"] is None and "bake" not in report["errors"]:
        pytest.skip("flail.bake_strike is not registered in this build yet; nothing to bake")
    assert report["bake"] is not None, errors(report)
    assert report["bake"]["result"] == ["FINISHED"]
    assert report["bake"]["action"], "bake_strike finished but the armature has no action"
    # The bake ran the chain's substeps through the compiled kernel: numba compiled it for them.
    assert report["bake"]["kernel_signatures"] >= 1, report["bake"]
