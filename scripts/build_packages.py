"""Build one extension zip per platform, each carrying that platform's scipy, numba and llvmlite wheels.

python scripts/build_packages.py [--out dist] [--wheels-dir wheels] [--platforms linux-x64,windows-x64,...]
                                 [--no-download] [--blender-ext PATH] [--valid-tags PATH] [--pin NAME==VERSION]

Blender ships numpy but not scipy or numba, so a zip that installs in a real Blender has to bring them as
bundled wheels (numba needs llvmlite). The committed ``blender_manifest.toml`` stays wheel-less (the
development build and the test suite take these packages from the virtual environment and never need the
package index); this script downloads the wheels once into ``--wheels-dir``, stages a copy of the sources
with a manifest that lists them, and builds and validates the zips with Blender's own ``blender_ext.py``.

Runs with any Python that can import ``bpy`` (only used to find ``blender_ext.py``), or with any Python
3.11 given ``--blender-ext``. Exit status: 0 built, 1 failed, 2 bad arguments, 3 package index unreachable.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # Blender's -P does not put scripts/ there
import _bootstrap  # noqa: E402

ROOT = _bootstrap.ROOT
MANIFEST = "blender_manifest.toml"

PYTHON_VERSION = "3.11"  # Blender 4.2 to 5.0 all embed CPython 3.11
PYTHON_TAG = "cp311"

# The packages each zip bundles, and the one home of their versions. requirements.txt and
# requirements-blender42.txt pin the same versions (check_pins), so the tests run on what users get.
BUNDLED: dict[str, str] = {"scipy": "1.14.1", "numba": "0.62.1", "llvmlite": "0.45.1"}
REQUIREMENTS = ("requirements.txt", "requirements-blender42.txt")

# Blender platform -> the wheel platform tags accepted, each passed to pip as a --platform, oldest OS first.
# The packages are built for different lowest OS versions: on macOS x64 scipy's wheel is tagged 10.13,
# numba's and llvmlite's 10.15; on macOS arm64 numba's and llvmlite's are tagged 11.0, scipy's 12.0.
PLATFORM_TAGS: dict[str, tuple[str, ...]] = {
    "linux-x64": ("manylinux_2_17_x86_64",),
    "windows-x64": ("win_amd64",),
    "macos-arm64": ("macosx_11_0_arm64", "macosx_12_0_arm64"),
    "macos-x64": ("macosx_10_13_x86_64", "macosx_10_15_x86_64"),
}
DEFAULT_PLATFORMS = ("linux-x64", "windows-x64", "macos-arm64", "macos-x64")

# The numpy each supported Blender release bundles; every bundled wheel must accept every one of them.
BLENDER_NUMPY: dict[str, str] = {"4.2": "1.24.3", "4.5": "1.26.4", "5.0": "1.26.4"}

# Top-level entries never staged: environments, caches and build output (large, and never packaged).
SKIP_TOP_LEVEL = {"node_modules", "out", "dist", "build", "wheels"}

# pip's messages when it could not reach the index at all (as opposed to a missing release).
NETWORK_ERROR = re.compile(
    r"NewConnectionError|Failed to establish a new connection|Temporary failure in name resolution|"
    r"Name or service not known|Network is unreachable|No route to host|Connection refused|"
    r"ConnectTimeoutError|ReadTimeoutError|Max retries exceeded|ProxyError|Read timed out",
)

EXIT_FAILED = 1
EXIT_NETWORK = 3


class BuildError(Exception):
    """A failure with the one-line message the user sees, and the exit status it maps to."""

    def __init__(self, message: str, code: int = EXIT_FAILED) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class Tooling:
    blender_ext: Path
    valid_tags: Path | None  # None: tag validation disabled


# --- locating Blender's tooling ---------------------------------------------------------------------------


def locate_tooling(blender_ext: Path | None, valid_tags: str | None) -> Tooling:
    """Find ``blender_ext.py`` (from ``bpy`` unless given) and the tags file that sits beside it."""
    if blender_ext is None:
        try:
            import bpy
        except ImportError as error:
            raise BuildError(f"cannot import bpy ({error}); pass --blender-ext PATH/blender_ext.py") from None
        scripts = Path(bpy.utils.system_resource("SCRIPTS"))
        blender_ext = scripts / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    blender_ext = blender_ext.resolve()
    if not blender_ext.is_file():
        raise BuildError(f"blender_ext.py not found at {blender_ext}")
    if valid_tags == "":
        return Tooling(blender_ext, None)
    # scripts/addons_core/bl_pkg/cli/blender_ext.py -> scripts/modules/_bpy_internal/extensions/tags.py
    tags = Path(valid_tags) if valid_tags else blender_ext.parents[3] / "modules/_bpy_internal/extensions/tags.py"
    if not tags.is_file():
        raise BuildError(f"valid-tags file not found at {tags}; pass --valid-tags PATH (or '' to skip)")
    return Tooling(blender_ext, tags.resolve())


# --- wheels -----------------------------------------------------------------------------------------------


def wheel_platform_tags(filename: str) -> set[str]:
    """The platform tags of a wheel file name (a compressed tag set such as ``a.b`` gives both)."""
    stem = filename.removesuffix(".whl")
    parts = stem.split("-")
    if len(parts) not in (5, 6):
        return set()
    return set(parts[-1].split("."))


def wheel_matches(filename: str, package: str, version: str, platform: str) -> bool:
    prefix = f"{package.replace('-', '_')}-{version}-{PYTHON_TAG}-{PYTHON_TAG}-"  # a wheel name spells - as _
    return filename.startswith(prefix) and bool(wheel_platform_tags(filename) & set(PLATFORM_TAGS[platform]))


def cached_wheel(wheels_dir: Path, package: str, version: str, platform: str) -> Path | None:
    """A complete wheel already in the cache (downloads land there only once finished)."""
    if not wheels_dir.is_dir():
        return None
    for path in sorted(wheels_dir.glob("*.whl")):
        if wheel_matches(path.name, package, version, platform) and zipfile.is_zipfile(path):
            return path
    return None


def download_wheels(wheels_dir: Path, pins: dict[str, str], platform: str, timeout: float) -> dict[str, Path]:
    """Fetch the cp311 wheels of ``pins`` for one platform with one pip call, into a temporary folder,
    then move them in place."""
    wheels_dir.mkdir(parents=True, exist_ok=True)
    what = ", ".join(f"{name} {version}" for name, version in pins.items())
    with tempfile.TemporaryDirectory(prefix=".download-", dir=wheels_dir) as tmp:
        command = [
            sys.executable,
            "-m",
            "pip",
            "download",
            "--no-deps",
            "--only-binary=:all:",
            "--python-version",
            PYTHON_VERSION,
            "--implementation",
            "cp",
            "--abi",
            PYTHON_TAG,
            *(option for tag in PLATFORM_TAGS[platform] for option in ("--platform", tag)),
            "--timeout",
            "60",
            "--retries",
            "2",
            "--disable-pip-version-check",
            "--dest",
            tmp,
            *(f"{name}=={version}" for name, version in pins.items()),
        ]
        try:
            proc = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise BuildError(f"pip download of {what} for {platform} timed out", EXIT_NETWORK) from None
        output = proc.stdout + proc.stderr
        if proc.returncode != 0:
            last = next((line for line in reversed(output.splitlines()) if line.strip()), "no output")
            if NETWORK_ERROR.search(output):
                raise BuildError(
                    f"package index unreachable while downloading {what} for {platform}: {last}", EXIT_NETWORK
                )
            raise BuildError(f"pip could not download {what} for {platform}: {last}")
        found = sorted(Path(tmp).glob("*.whl"))
        wheels = {}
        for name, version in pins.items():
            matching = [p for p in found if wheel_matches(p.name, name, version, platform)]
            if len(matching) != 1:
                names = ", ".join(p.name for p in found) or "nothing"
                tags = " or ".join(PLATFORM_TAGS[platform])
                raise BuildError(f"pip gave {names} for {platform}; expected one {name} {version} wheel tagged {tags}")
            wheels[name] = matching[0]
        if len(found) != len(pins):
            raise BuildError(f"pip gave {', '.join(p.name for p in found)} for {platform}; expected only {what}")
        targets = {}
        for name, path in wheels.items():
            targets[name] = wheels_dir / path.name
            os.replace(path, targets[name])
    return targets


def ensure_wheels(
    wheels_dir: Path, pins: dict[str, str], platforms: Sequence[str], download: bool, timeout: float
) -> dict[str, dict[str, Path]]:
    """Each platform's wheel of each pinned package, from the cache or else downloaded."""
    wheels: dict[str, dict[str, Path]] = {}
    for platform in platforms:
        cached = {name: cached_wheel(wheels_dir, name, version, platform) for name, version in pins.items()}
        missing = {name: pins[name] for name, wheel in cached.items() if wheel is None}
        if missing:
            what = ", ".join(f"{name} {version}" for name, version in missing.items())
            if not download:
                raise BuildError(f"no {what} wheel for {platform} in {wheels_dir} (and --no-download)")
            print(f"build_packages: downloading {what} for {platform}", flush=True)
            cached.update(download_wheels(wheels_dir, missing, platform, timeout))
        wheels[platform] = {name: cached[name] for name in pins}
    return wheels


# --- requirements: the pins against the requirements files, each wheel's own against the bundle and numpy


def normalize(name: str) -> str:
    """A project name as pip compares it (``Foo_Bar.baz`` is ``foo-bar-baz``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def requirement_pins(path: Path) -> dict[str, str]:
    """The ``name==version`` lines of a requirements file, by normalized name."""
    pins = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        match = re.fullmatch(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*==\s*([^\s;#]+)\s*(#.*)?", line)
        if match:
            pins[normalize(match.group(1))] = match.group(2)
    return pins


def check_pins(root: Path = ROOT) -> None:
    """Refuse to build when ``BUNDLED`` and the requirements files pin different versions."""
    differences = []
    for file in REQUIREMENTS:
        path = root / file
        if not path.is_file():
            raise BuildError(f"no {file} in {root}, to check the bundled pins against")
        pins = requirement_pins(path)
        for name, version in BUNDLED.items():
            if pins.get(name) != version:
                differences.append(f"{file} pins {name}=={pins[name]}" if name in pins else f"{file} lacks {name}")
    if differences:
        bundled = ", ".join(f"{name}=={version}" for name, version in BUNDLED.items())
        raise BuildError(f"BUNDLED ({bundled}) and the requirements differ: {'; '.join(differences)}")


def _release(version: str) -> tuple[int, ...]:
    match = re.match(r"\d+(\.\d+)*", version.strip())
    if not match:
        raise BuildError(f"cannot read the version {version!r}")
    return tuple(int(part) for part in match.group(0).split("."))


def _pad(a: tuple[int, ...], b: tuple[int, ...]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    n = max(len(a), len(b))
    return a + (0,) * (n - len(a)), b + (0,) * (n - len(b))


def satisfies(version: str, specifier: str) -> bool:
    """Whether the final release ``version`` meets a comma-separated specifier such as ``<2.3,>=1.23.5``.

    Only the plain comparison operators are understood; anything else fails loudly rather than
    passing a check it did not make. A bound may carry a pre-release or dev suffix after ``>=`` or ``<``
    only (numba asks for ``llvmlite>=0.45.0dev0``): for a final release v, ``v >= X.dev0`` holds exactly
    when ``v >= X`` does, and ``v < X.dev0`` exactly when ``v < X``.
    """
    if not re.fullmatch(r"\d+(\.\d+)*", version):
        raise BuildError(f"cannot check {version!r}: only final releases are checked")
    ops = {
        "<": lambda a, b: a < b,
        "<=": lambda a, b: a <= b,
        ">": lambda a, b: a > b,
        ">=": lambda a, b: a >= b,
        "==": lambda a, b: a == b,
        "!=": lambda a, b: a != b,
    }
    for clause in filter(None, (c.strip() for c in specifier.split(","))):
        match = re.fullmatch(r"(<=|>=|==|!=|<|>)\s*(\d+(?:\.\d+)*)((?:[.-]?(?:a|b|rc|dev)\d*)*)", clause)
        if not match or (match.group(3) and match.group(1) not in (">=", "<")):
            raise BuildError(f"cannot check the version specifier {clause!r}")
        op, bound = match.group(1), match.group(2)
        if not ops[op](*_pad(_release(version), _release(bound))):
            return False
    return True


def wheel_requirements(wheel: Path) -> dict[str, str]:
    """A wheel's ``Requires-Dist`` by normalized name, with their specifiers, leaving out those of extras.

    Other environment markers are read as always true: the check is then stricter than pip, never looser.
    """
    with zipfile.ZipFile(wheel) as archive:
        metadata = next((n for n in archive.namelist() if n.endswith(".dist-info/METADATA")), None)
        if metadata is None:
            raise BuildError(f"{wheel.name} has no METADATA")
        text = archive.read(metadata).decode("utf-8", "replace")
    requirements = {}
    for line in text.splitlines():
        if not line.startswith("Requires-Dist:"):
            continue
        requirement, _, marker = line.removeprefix("Requires-Dist:").partition(";")
        if "extra" in marker:
            continue
        match = re.fullmatch(
            r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(?:\[[^\]]*\])?\s*\(?\s*([^)]*?)\s*\)?\s*", requirement
        )
        if not match:
            raise BuildError(f"{wheel.name}: cannot read the requirement {requirement.strip()!r}")
        requirements[normalize(match.group(1))] = match.group(2)
    return requirements


def check_requirements(wheels: dict[str, dict[str, Path]], pins: dict[str, str]) -> dict[str, dict[str, str]]:
    """Refuse wheels whose requirements a zip would not meet: numpy must accept every supported Blender's,
    a bundled package must be at its pin, and nothing else may be required (the zip would not carry it).

    Returns, for each package, what its wheels require (specifiers joined with ``" / "`` where the
    platforms' wheels disagree).
    """
    found: dict[str, dict[str, set[str]]] = {name: {} for name in pins}
    for platform_wheels in wheels.values():
        for name, wheel in platform_wheels.items():
            for dependency, specifier in wheel_requirements(wheel).items():
                found[name].setdefault(dependency, set()).add(specifier)
    for name, dependencies in found.items():
        for dependency, specifiers in sorted(dependencies.items()):
            for specifier in sorted(specifiers):
                needs = f"{name} {pins[name]} requires {dependency}{specifier}"
                if dependency == "numpy":
                    rejected = [
                        f"Blender {b} (numpy {v})" for b, v in BLENDER_NUMPY.items() if not satisfies(v, specifier)
                    ]
                    if rejected:
                        raise BuildError(f"{needs}, which excludes {', '.join(rejected)}")
                elif dependency in pins:
                    if not satisfies(pins[dependency], specifier):
                        raise BuildError(f"{needs}, but the zips bundle {dependency} {pins[dependency]}")
                else:
                    raise BuildError(f"{needs}, which neither Blender nor the zips provide")
    return {
        name: {dependency: " / ".join(sorted(s)) for dependency, s in sorted(dependencies.items())}
        for name, dependencies in found.items()
    }


# --- staging ----------------------------------------------------------------------------------------------


def _ignore(top: Path):
    """copytree filter: no dot-entries or build output at the top, no bytecode anywhere."""

    def ignore(directory: str, names: list[str]) -> set[str]:
        skipped = {n for n in names if n == "__pycache__" or n.endswith((".pyc", ".zip"))}
        if Path(directory).resolve() == top:
            skipped |= {n for n in names if n.startswith(".") or n in SKIP_TOP_LEVEL}
        return skipped

    return ignore


_TABLE_HEADER = re.compile(r"^\s*\[{1,2}[^\]\[]+\]{1,2}\s*(#.*)?$")


def staged_manifest(text: str, wheel_paths: Sequence[str], platforms: Sequence[str]) -> str:
    """The committed manifest with ``platforms`` and ``wheels`` added as top-level keys.

    They go right before the first table header (top-level keys must precede tables); the result is
    parsed back and compared with the original so that a manifest this edit would mangle is refused.
    """
    original = tomllib.loads(text)
    for key in ("wheels", "platforms"):
        if key in original:
            raise BuildError(f"the committed {MANIFEST} declares {key!r}; it must stay wheel-less for dev builds")

    def toml_list(items: Iterable[str]) -> str:
        return "[" + ", ".join(f'"{item}"' for item in items) + "]"

    block = [
        "# Added by scripts/build_packages.py for the release build; not in the committed manifest.",
        f"platforms = {toml_list(platforms)}",
        f"wheels = {toml_list(wheel_paths)}",
        "",
    ]
    lines = text.splitlines()
    at = next((i for i, line in enumerate(lines) if _TABLE_HEADER.match(line)), len(lines))
    result = "\n".join([*lines[:at], *block, *lines[at:]]) + "\n"
    parsed = tomllib.loads(result)
    if parsed.pop("platforms", None) != list(platforms) or parsed.pop("wheels", None) != list(wheel_paths):
        raise BuildError(f"could not add wheels to {MANIFEST} (unexpected layout)")
    if parsed != original:
        raise BuildError(f"adding wheels changed other fields of {MANIFEST} (unexpected layout)")
    return result


def stage(source: Path, stage_dir: Path, wheels: dict[str, dict[str, Path]], platforms: Sequence[str]) -> Path:
    """A copy of the sources plus ``wheels/`` and the release manifest, for ``blender_ext.py build``."""
    tree = stage_dir / "source"
    shutil.copytree(source, tree, ignore=_ignore(source.resolve()), symlinks=False)
    (tree / "wheels").mkdir()
    paths = []
    for platform in platforms:
        for wheel in wheels[platform].values():
            target = tree / "wheels" / wheel.name
            if target.exists():
                continue  # a wheel two platforms share is listed once
            try:
                os.link(wheel, target)  # the wheels are large; a hard link when the file system allows
            except OSError:
                shutil.copy2(wheel, target)
            paths.append(f"./wheels/{wheel.name}")
    manifest = tree / MANIFEST
    manifest.write_text(staged_manifest(manifest.read_text(encoding="utf-8"), paths, platforms), encoding="utf-8")
    return tree


# --- building ---------------------------------------------------------------------------------------------


def run_blender_ext(tooling: Tooling, args: Sequence[str], timeout: float) -> subprocess.CompletedProcess:
    tags = ["--valid-tags", str(tooling.valid_tags) if tooling.valid_tags else ""]
    command = [sys.executable, str(tooling.blender_ext), args[0], *tags, *args[1:]]
    try:
        return subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise BuildError(f"blender_ext.py {args[0]} timed out after {timeout:.0f} s") from None


def _last_line(proc: subprocess.CompletedProcess) -> str:
    lines = [line.strip() for line in (proc.stdout + proc.stderr).splitlines() if line.strip()]
    errors = [line for line in lines if "error" in line.lower()]
    return (errors or lines or ["no output"])[-1]


def zip_name(manifest: dict, platform: str) -> str:
    return f"{manifest['id']}-{manifest['version']}-{platform.replace('-', '_')}.zip"


def check_zip(path: Path, wheels: dict[str, Path]) -> None:
    """Each platform's zip must carry exactly its own wheels, one per bundled package (blender_ext.py
    filters the staged wheels by their platform tags)."""
    with zipfile.ZipFile(path) as archive:
        held = sorted(n for n in archive.namelist() if n.endswith(".whl"))
    expected = sorted(f"wheels/{wheel.name}" for wheel in wheels.values())
    if held != expected:
        raise BuildError(f"{path.name} holds wheels {held}; expected exactly {expected}")


def build(
    source: Path,
    out: Path,
    wheels: dict[str, dict[str, Path]],
    platforms: Sequence[str],
    tooling: Tooling,
    timeout: float,
) -> list[Path]:
    """Stage, build with --split-platforms, validate, and only then move the zips into ``out``."""
    manifest = tomllib.loads((source / MANIFEST).read_text(encoding="utf-8"))
    out.mkdir(parents=True, exist_ok=True)
    with (
        tempfile.TemporaryDirectory(prefix="flail-stage-") as stage_tmp,
        tempfile.TemporaryDirectory(prefix=".build-", dir=out) as build_tmp,
    ):
        tree = stage(source, Path(stage_tmp), wheels, platforms)
        args = ["build", "--split-platforms", "--source-dir", str(tree), "--output-dir", build_tmp]
        proc = run_blender_ext(tooling, args, timeout)
        if proc.returncode != 0:
            raise BuildError(f"blender_ext.py build failed: {_last_line(proc)}")
        built = []
        for platform in platforms:
            path = Path(build_tmp) / zip_name(manifest, platform)
            if not path.is_file():
                raise BuildError(f"blender_ext.py build did not produce {path.name}")
            check_zip(path, wheels[platform])
            proc = run_blender_ext(tooling, ["validate", str(path)], timeout)
            if proc.returncode != 0:
                raise BuildError(f"{path.name} does not validate: {_last_line(proc)}")
            built.append(path)
        results = []
        for path in built:
            target = out / path.name
            os.replace(path, target)
            results.append(target)
    return results


# --- command line -----------------------------------------------------------------------------------------


def parse_platforms(text: str) -> list[str]:
    platforms = list(dict.fromkeys(p.strip() for p in text.split(",") if p.strip()))
    unknown = [p for p in platforms if p not in PLATFORM_TAGS]
    if unknown or not platforms:
        raise argparse.ArgumentTypeError(
            f"unknown platform(s) {', '.join(unknown) or '(none given)'}; allowed: {', '.join(PLATFORM_TAGS)}"
        )
    return platforms


def parse_pin(text: str) -> tuple[str, str]:
    name, sep, version = text.partition("==")
    name, version = normalize(name.strip()), version.strip()
    if not sep or name not in BUNDLED or not re.fullmatch(r"\d+(\.\d+)*", version):
        raise argparse.ArgumentTypeError(
            f"expected NAME==VERSION with NAME one of {', '.join(BUNDLED)} and a final release, got {text!r}"
        )
    return name, version


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="build_packages.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "dist", help="folder for the zips (default: dist/)")
    parser.add_argument(
        "--wheels-dir", type=Path, default=ROOT / "wheels", help="download cache for the wheels (default: wheels/)"
    )
    parser.add_argument(
        "--platforms",
        type=parse_platforms,
        default=list(DEFAULT_PLATFORMS),
        help=f"comma-separated Blender platforms (default: {','.join(DEFAULT_PLATFORMS)})",
    )
    parser.add_argument("--no-download", action="store_true", help="use only wheels already in --wheels-dir")
    parser.add_argument("--source-dir", type=Path, default=ROOT, help="extension sources (default: this repository)")
    parser.add_argument("--blender-ext", type=Path, help="path to blender_ext.py (default: the one inside bpy)")
    parser.add_argument(
        "--valid-tags", help="tags file for validation (default: the one beside blender_ext.py; '' disables)"
    )
    parser.add_argument(
        "--pin",
        type=parse_pin,
        action="append",
        default=[],
        metavar="NAME==VERSION",
        help="bundle another version of one of the packages, for a trial (repeatable; default: "
        + ", ".join(f"{name}=={version}" for name, version in BUNDLED.items())
        + ")",
    )
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds allowed per pip or blender_ext call")
    args = parser.parse_args(argv)

    try:
        if not (args.source_dir / MANIFEST).is_file():
            raise BuildError(f"no {MANIFEST} in {args.source_dir}")
        check_pins()
        pins = {**BUNDLED, **dict(args.pin)}
        for name, version in args.pin:
            if version != BUNDLED[name]:
                print(
                    f"build_packages: note: {name} {version} instead of the pinned {BUNDLED[name]}; "
                    f"the test environments have {BUNDLED[name]}",
                    flush=True,
                )
        tooling = locate_tooling(args.blender_ext, args.valid_tags)
        wheels = ensure_wheels(args.wheels_dir, pins, args.platforms, not args.no_download, args.timeout)
        requirements = check_requirements(wheels, pins)
        for name, needs in requirements.items():
            said = ", ".join(f"{dependency}{specifier}" for dependency, specifier in needs.items()) or "nothing"
            print(f"build_packages: {name} {pins[name]} requires {said}", flush=True)
        print(f"build_packages: Blender numpy: {', '.join(f'{b} {v}' for b, v in BLENDER_NUMPY.items())}", flush=True)
        zips = build(args.source_dir.resolve(), args.out.resolve(), wheels, args.platforms, tooling, args.timeout)
    except BuildError as error:
        print(f"build_packages: error: {error}", file=sys.stderr)
        return error.code
    except OSError as error:
        print(f"build_packages: error: {error}", file=sys.stderr)
        return EXIT_FAILED
    for path in zips:
        print(f"{path}\t{path.stat().st_size / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main(_bootstrap.script_args()))
