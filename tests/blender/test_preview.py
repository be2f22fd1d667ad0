"""Preview renders of a baked strike: the MP4 has every frame of the strike, its frames show a moving
fighter, and the onion-skin still shows several poses; plus the onion-skin helpers themselves."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from solvers.scene import onion  # noqa: E402
from tests.blender.test_batch_bake import run_probe, run_script  # noqa: E402

pytestmark = pytest.mark.slow  # every test here waits on a bake in a new Blender or a module-wide one

WIDTH, HEIGHT = 320, 180


# --------------------------------------------------------------------------------------------------
# the pure helpers


def test_onion_frames_spread_over_the_range_and_hold_the_key():
    frames = onion.onion_frames(1, 25, 19, 7)
    assert frames == sorted(set(frames)) and 19 in frames and len(frames) == 7
    assert frames[0] == 1 and frames[-1] == 25
    assert onion.onion_frames(5, 7, 6, 10) == [5, 6, 7]
    assert onion.onion_frames(1, 30, 40, 1) == [30]
    with pytest.raises(ValueError):
        onion.onion_frames(10, 1, 5, 3)


def test_ghosts_fade_with_distance_from_the_key():
    alphas = onion.ghost_alphas([1, 10, 19, 22], 19, min_alpha=0.2)
    assert alphas[2] == 1.0 and alphas[0] == pytest.approx(0.2)
    assert alphas[0] < alphas[1] < alphas[2] and alphas[3] > alphas[1]


def test_composite_lays_stronger_poses_on_top():
    background = np.zeros((2, 2, 3))
    red = np.zeros((2, 2, 4))
    red[..., 0] = 1.0
    red[0, 0, 3] = 1.0  # only one pixel covered
    blue = np.zeros((2, 2, 4))
    blue[..., 2] = 1.0
    blue[..., 3] = 1.0
    out = onion.composite(background, [red, blue], np.array([1.0, 0.5]))
    assert out[0, 0].tolist() == [1.0, 0.0, 0.0]  # the solid pose ends on top of the faint one
    assert out[1, 1].tolist() == [0.0, 0.0, 0.5]  # the faint one shows at half strength
    assert onion.composite(background, [red], np.array([0.0])).tolist() == background.tolist()


# image checks of the tests' own


def difference_mask(image: np.ndarray, reference: np.ndarray, threshold: float = 0.06) -> np.ndarray:
    """Pixels (H, W) where any channel of ``image`` differs from ``reference`` by more than ``threshold``."""
    a = np.asarray(image, dtype=float)[..., :3]
    b = np.asarray(reference, dtype=float)[..., :3]
    if a.shape != b.shape:
        raise ValueError(f"shapes differ: {a.shape} and {b.shape}")
    return np.abs(a - b).max(axis=-1) > threshold


def is_blank(image: np.ndarray, tolerance: float = 0.02) -> bool:
    """True when the image is one flat colour (nothing rendered) to within ``tolerance``."""
    rgb = np.asarray(image, dtype=float)[..., :3]
    return bool(np.all(np.abs(rgb - rgb.reshape(-1, 3).mean(axis=0)) <= tolerance))


def test_image_statistics():
    flat = np.full((4, 4, 3), 0.3)
    assert is_blank(flat)
    spot = flat.copy()
    spot[1, 2] = 0.9
    assert not is_blank(spot)
    assert difference_mask(spot, flat).sum() == 1
    pixels = onion.pixels_from_image(np.arange(24, dtype=float).reshape(2, 3, 4))
    assert onion.image_from_pixels(pixels, 3, 2).tolist() == np.arange(24).reshape(2, 3, 4).tolist()


# --------------------------------------------------------------------------------------------------
# rendering, in fresh Blender processes


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    work = tmp_path_factory.mktemp("preview")
    baked = work / "baked"
    proc = run_script("bake.py", ["--target", "0", "-1.5", "0", "--out", str(baked)], work / "h1")
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (entry,) = json.loads((baked / "strikes_report.json").read_text())
    blend = str(baked / "strikes.blend")
    size = f"{WIDTH}x{HEIGHT}"
    movie = work / "movie"
    proc = run_script(
        "render_preview.py", ["--blend", blend, "--out", str(movie), "--resolution", size, "--onion", "6"], work / "h2"
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    single = work / "single"
    proc = run_script(
        "render_preview.py",
        ["--blend", blend, "--out", str(single), "--resolution", size, "--no-video"]
        + ["--onion-frames", str(entry["impact_frame"])],
        work / "h3",
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return {"entry": entry, "movie": movie, "single": single, "blend": blend, "work": work}


def frame_count(path, home) -> int:
    """Frames in a movie: ffprobe's count of decoded frames, else Blender's own reading of it."""
    ffprobe = shutil.which("ffprobe")
    if ffprobe:
        proc = subprocess.run(
            [ffprobe, "-v", "error", "-count_frames", "-select_streams", "v:0"]
            + ["-show_entries", "stream=nb_read_frames,codec_name", "-of", "json", str(path)],
            capture_output=True,
            text=True,
            timeout=60,
        )
        stream = json.loads(proc.stdout)["streams"][0]
        assert stream["codec_name"] == "h264"
        return int(stream["nb_read_frames"])
    code = 'import bpy, sys, json\nprint("RESULT:" + json.dumps(bpy.data.movieclips.load(sys.argv[1]).frame_duration))'
    return run_probe(code, [str(path)], home)


def decode(path) -> np.ndarray:
    """Every frame of a movie as (F, H, W, 3) floats, through ffmpeg."""
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        pytest.skip("ffmpeg is not installed (Debian: apt-get install ffmpeg): the movie's pixels are not checked")
    proc = subprocess.run(
        [ffmpeg, "-v", "error", "-i", str(path), "-f", "rawvideo", "-pix_fmt", "rgb24", "-"],
        capture_output=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    return np.frombuffer(proc.stdout, dtype=np.uint8).reshape(-1, HEIGHT, WIDTH, 3) / 255.0


def read_png(path) -> np.ndarray:
    image = bpy.data.images.load(str(path), check_existing=False)
    try:
        width, height = image.size
        flat = np.empty(width * height * 4, dtype=np.float32)
        image.pixels.foreach_get(flat)
        return onion.image_from_pixels(flat, width, height)[..., :3]
    finally:
        bpy.data.images.remove(image)


def test_the_movie_has_every_frame_of_the_strike(rendered):
    assert {p.name for p in rendered["movie"].iterdir()} == {"strike_01.mp4", "strike_01_onion.png"}
    count = frame_count(rendered["movie"] / "strike_01.mp4", rendered["work"] / "h4")
    assert count == rendered["entry"]["frame_count"]


def test_movie_frames_show_the_fighter_moving(rendered):
    frames = decode(rendered["movie"] / "strike_01.mp4")
    entry = rendered["entry"]
    assert len(frames) == entry["frame_count"]
    assert not any(is_blank(f) for f in frames)
    impact = entry["impact_frame"] - entry["frames"][0]
    moved = difference_mask(frames[impact], frames[0], threshold=0.15)
    assert 0.001 < moved.mean() < 0.3, moved.mean()  # the fighter moves, the ground and target stay
    changes = [difference_mask(a, b, threshold=0.15).mean() for a, b in zip(frames, frames[1:], strict=False)]
    assert sum(c > 0.0002 for c in changes) >= len(changes) // 2, changes


def test_onion_still_shows_several_poses(rendered):
    ghosts = read_png(rendered["movie"] / "strike_01_onion.png")
    alone = read_png(rendered["single"] / "strike_01_onion.png")
    assert ghosts.shape == alone.shape == (HEIGHT, WIDTH, 3)
    assert not is_blank(ghosts) and not is_blank(alone)
    # The same camera, background and key pose: what differs are the other poses, ghosted in.
    extra = difference_mask(ghosts, alone, threshold=0.04)
    assert 0.003 < extra.mean() < 0.3, extra.mean()
    # and they lie apart from one another: the extra pixels spread over a wide part of the picture
    columns = np.flatnonzero(extra.any(axis=0))
    assert columns.max() - columns.min() > WIDTH * 0.1


def test_unknown_strike_is_bad_usage(rendered, tmp_path):
    proc = run_script("render_preview.py", ["--blend", rendered["blend"], "--action", "nope"], tmp_path / "home")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("render_preview.py: error: no strike named 'nope'") and "strike_01" in lines[-1]
    proc = run_script("render_preview.py", ["--resolution", "321x180"], tmp_path / "home")
    assert proc.returncode == 2 and "even" in proc.stderr
