"""The command-line scripts' output files: written whole under a temporary name and moved into place, the
checks that an output can be written before anything is baked, and the manifest that publishes a run's
files as one set (see scripts/bake.py's docstring)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import sys
from collections.abc import Iterator
from pathlib import Path

from _bootstrap import UsageError
from flail_strike.flail_addon.batch import INTERRUPTS, progress

# --------------------------------------------------------------------------------------------------
# output files

PART_FILE = re.compile(r"\..+\.part-(\d+)(\..*)?")  # a temporary file: .NAME.part-PID[.SUFFIX[@]]
BLEND_MAGIC = (b"BLENDER", b"\x28\xb5\x2f\xfd", b"\x1f\x8b")  # a .blend: plain, zstd or gzip compressed
MANIFEST_FORMAT = "flail-strike batch manifest 1"


def temp_path(final: Path) -> Path:
    """The hidden temporary name a file is written under before it is moved into place."""
    return final.with_name(f".{final.stem}.part-{os.getpid()}{final.suffix}")


def _discard(temp: Path) -> str | None:
    """Remove a temporary file (and Blender's own ``@`` file beside it); a problem doing so is returned,
    never raised, so that it cannot replace the error that made the write fail."""
    problems = []
    for path in (temp, temp.with_name(temp.name + "@")):
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        except OSError as error:
            problems.append(f"its temporary file {path} could not be removed ({error.strerror or error})")
    return "; ".join(problems) or None


@contextlib.contextmanager
def atomic_path(final: Path) -> Iterator[Path]:
    """A temporary path beside ``final`` (same suffix) that replaces ``final`` when the block succeeds
    and is removed when it fails, so a reader never sees a half-written file."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    temp = temp_path(final)
    try:
        yield temp
        if not temp.exists():
            raise RuntimeError(f"nothing was written to {temp}")
        os.replace(temp, final)
    except BaseException as error:
        problem = _discard(temp)
        if problem:
            error.add_note(problem)
        raise


def write_json(path: Path, data) -> None:
    with atomic_path(path) as temp:
        temp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def file_digest(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def one_line(error: BaseException) -> str:
    """An error as one line: an operator's RuntimeError carries "Error: " and, when the operator's Python
    raised, its whole traceback and a "Location:" line; the traceback's last line says what went wrong."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    lines = [line for line in lines if not line.startswith("Location: ")] or lines
    text = lines[-1] if lines else type(error).__name__
    text = text.removeprefix("Error: ").strip()
    if isinstance(error, OSError) and error.strerror:
        text = f"{error.strerror}" + (f": {error.filename}" if error.filename else "")
    elif not isinstance(error, RuntimeError | ValueError):
        text = f"{type(error).__name__}: {text}"
    notes = getattr(error, "__notes__", [])
    return "; ".join([text, *notes])


class Outputs:
    """The files of one run, published as a set by a manifest written last.

    ``NAME_manifest.json`` lists every file of the run with its size and SHA-256. The previous run's
    manifest is withdrawn just before this run replaces its first file, and the new one is written
    (atomically) after every other file, so a manifest is never beside a mixed set: a run that is killed
    or interrupted on the way leaves either the previous complete set or no manifest at all. A file that
    cannot be written is reported, listed as lost, and the others are still written."""

    def __init__(self, manifest: Path, log=None) -> None:
        self.manifest = manifest
        self.written: list[Path] = []
        self.lost: list[tuple[Path, str]] = []
        self.withdrawn = False
        self.log = log or progress

    def _withdraw(self) -> None:
        """Take the previous run's manifest away before the set it describes changes."""
        if not self.withdrawn:
            with contextlib.suppress(FileNotFoundError):
                self.manifest.unlink()
            self.withdrawn = True

    def write(self, path: Path, writer) -> bool:
        """Write ``path`` through ``writer(temp)`` and move it into place; False (and the file listed as
        lost, with why) when that fails."""
        try:
            self._withdraw()
            with atomic_path(path) as temp:
                writer(temp)
                INTERRUPTS.check()  # an interrupted write is never moved into place
        except Exception as error:  # whatever the cause, the other files are still written
            self.lose(path, one_line(error))
            return False
        self.written.append(path)
        self.log(f"bake: wrote {path}")
        return True

    def lose(self, path: Path, why: str) -> None:
        self.lost.append((path, why))
        print(f"bake.py: lost: {path}: {why}", file=sys.stderr, flush=True)

    def _entry(self, path: Path) -> dict:
        relative = os.path.relpath(path.resolve(), self.manifest.parent.resolve())
        return {"path": Path(relative).as_posix(), "bytes": path.stat().st_size, "sha256": file_digest(path)}

    def publish(self, summary: dict) -> bool:
        """Write the manifest, last; False (reported) when it cannot be written."""
        INTERRUPTS.check()
        try:
            self._withdraw()
            data = {
                "format": MANIFEST_FORMAT,
                **summary,
                "files": [self._entry(p) for p in self.written],
                "lost": [{"path": str(p), "error": why} for p, why in self.lost],
            }
            write_json(self.manifest, data)
        except Exception as error:
            self.lose(self.manifest, one_line(error))
            return False
        self.log(f"bake: wrote {self.manifest} ({len(self.written)} file(s) of this run)")
        return True

    def state(self) -> str:
        """What an interrupted run leaves, in words."""
        if not self.withdrawn:
            return f"nothing written; the previous set in {self.manifest.parent} is as it was"
        return f"no manifest written ({self.manifest}): the files in {self.manifest.parent} are not a complete set"


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` still runs; on Windows, where signal 0 would be a Ctrl-C event, every
    process is taken to be alive (its stale files are then kept, never a live run's removed)."""
    if os.name == "nt":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_parts(folders, log=None) -> list[Path]:
    """Remove the temporary files that runs killed on the way left in ``folders`` (their process is
    gone); those of running processes are left alone."""
    log = log or progress
    removed = []
    for folder in folders:
        try:
            names = sorted(p for p in Path(folder).iterdir() if p.is_file())
        except OSError:
            continue
        for path in names:
            match = PART_FILE.fullmatch(path.name)
            if match is None or process_alive(int(match.group(1))):
                continue
            try:
                path.unlink()
            except OSError as error:
                log(f"bake: could not remove stale temporary file {path} ({error.strerror or error})")
                continue
            removed.append(path)
            log(f"bake: removed stale temporary file {path} (its process {match.group(1)} is gone)")
    return removed


# --------------------------------------------------------------------------------------------------
# checks before anything is baked


def _nearest_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (where missing folders would be made)."""
    path = Path(os.path.abspath(path))
    while not path.exists() and path.parent != path:
        path = path.parent
    return path


def check_folder_writable(folder: Path, what: str, named: Path | None = None) -> None:
    """UsageError unless files can be created in ``folder`` (or, if it is missing, in the folder it would
    be made in); the message names ``what`` and ``named`` (default: the folder). Tried by creating and
    removing a probe file, since os.access answers yes to root for places no one can write in, such as
    /proc, /sys or a read-only mount."""
    named = folder if named is None else named
    try:
        if folder.exists() and not folder.is_dir():
            where = "" if folder == named else f": {folder}"
            raise UsageError(f"{what} {named}{where} is a file, not a folder")
        existing = _nearest_existing(folder)
        if not existing.is_dir():
            raise UsageError(f"{what} {named}: {existing} is a file, not a folder")
    except OSError as error:
        raise UsageError(f"{what} {named}: cannot look at {folder} ({error.strerror or error})") from None
    if not os.access(existing, os.W_OK | os.X_OK):
        raise UsageError(f"{what} {named}: no permission to write in {existing}")
    probe = existing / f".flail-write-test.part-{os.getpid()}"
    try:
        probe.open("xb").close()
        probe.unlink()
    except OSError as error:
        raise UsageError(f"{what} {named}: cannot create a file in {existing} ({error.strerror or error})") from None


def check_output_file(path: Path, what: str) -> None:
    """UsageError when an output's own path is taken by a folder (it could never be replaced)."""
    if path.is_dir():
        raise UsageError(f"{what} {path} is a folder: it would be replaced by a file")


def check_blend_file(path: Path) -> None:
    """UsageError unless ``path`` is a readable .blend (plain or compressed), checked by its first bytes."""
    if not path.is_file():
        raise UsageError(f".blend not found: {path}")
    try:
        with open(path, "rb") as handle:
            head = handle.read(7)
    except OSError as error:
        raise UsageError(f"--blend {path}: cannot read it ({error.strerror or error})") from None
    if not head.startswith(BLEND_MAGIC):
        raise UsageError(f"--blend {path} is not a .blend file (it does not start as one)")
