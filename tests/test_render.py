"""Rendering: pictures are the asked size and show the body, movies hold every frame, bad input is exit 2."""
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest
from conftest import ROOT

from softbody.render import fit_camera, parse_camera, parse_size

SCENE = """
[simulation]
duration = 0.3
frame_rate = 30
[[body]]
name = "sheet"
type = "cloth"
origin = [-0.5, 0.6, -0.5]
size = [1.0, 1.0]
resolution = [8, 8]
stiffness = 200.0
radius = 0.01
[[collider]]
name = "ball"
shape = "sphere"
center = [0.0, 0.2, 0.0]
radius = 0.3
[[collider]]
name = "floor"
shape = "plane"
"""
FRAMES = 10  # 0.3 s at 30 frames/s, the initial state included


def softbody(*args):
    return subprocess.run([sys.executable, "-m", "softbody", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A short cloth-on-sphere run, rendered by ``softbody run --render``."""
    out = tmp_path_factory.mktemp("render")
    (out / "drop.toml").write_text(SCENE)
    r = softbody("run", out / "drop.toml", "--out", out / "run", "--quiet", "--render", "--size", "160x120")
    assert r.returncode == 0, r.stderr
    return out / "run"


def test_run_render_writes_pngs_and_mp4(run_dir):
    pngs = sorted((run_dir / "png").glob("drop_*.png"))
    assert len(pngs) == FRAMES
    assert imageio.imread(pngs[0]).shape == (120, 160, 3)
    reader = imageio.get_reader(run_dir / "drop.mp4")
    assert reader.count_frames() == FRAMES and reader.get_meta_data()["fps"] == pytest.approx(30)


def test_png_shows_the_body(run_dir, tmp_path):
    r = softbody("render", run_dir / "drop.pvd", "--png", tmp_path, "--size", "320x240", "--color", "none")
    assert r.returncode == 0, r.stderr
    image = imageio.imread(tmp_path / "drop_00000.png").astype(int)
    assert image.shape == (240, 320, 3)
    assert (image[0, 0] == 255).all()  # the white background above the floor
    body = (image[..., 0] - image[..., 2] > 30)  # the sandy-brown body; background and colliders are grey/white
    assert 0.02 < body.mean() < 0.9


def test_speed_colours_differ_between_frames(run_dir, tmp_path):
    r = softbody("render", run_dir / "drop.pvd", "--png", tmp_path, "--size", "160x120", "--color", "stretch")
    assert r.returncode == 0, r.stderr
    first, last = (imageio.imread(tmp_path / f"drop_{n:05d}.png").astype(int) for n in (0, FRAMES - 1))
    assert np.abs(first - last).sum(axis=2).astype(bool).mean() > 0.01  # the cloth fell and stretched


def test_gif_has_every_frame(run_dir, tmp_path):
    r = softbody("render", run_dir / "drop.pvd", "--movie", tmp_path / "m.gif", "--size", "96x64")
    assert r.returncode == 0, r.stderr
    assert len(imageio.mimread(tmp_path / "m.gif")) == FRAMES
    assert not (run_dir / "png_unused").exists()


def test_vtu_frames_carry_stretch(run_dir):
    import pyvista as pv

    first, last = (pv.read(run_dir / "frames" / f"sheet_{n:05d}.vtu") for n in (0, FRAMES - 1))
    np.testing.assert_allclose(first.point_data["stretch"], 0, atol=1e-6)  # rest lengths are the initial ones
    assert np.abs(last.point_data["stretch"]).max() > 1e-4


@pytest.mark.parametrize("args, message", [
    (["missing.pvd"], "missing.pvd: file not found"),
    (["{pvd}", "--size", "12"], "--size '12': expected WIDTHxHEIGHT"),
    (["{pvd}", "--camera", "1,2"], "--camera '1,2': expected one of iso"),
    (["{pvd}", "--movie", "m.avi"], "--movie m.avi: expected a file ending in .mp4 or .gif"),
])
def test_bad_input_is_one_line_and_exit_2(run_dir, args, message):
    r = softbody("render", *[a.format(pvd=run_dir / "drop.pvd") for a in args])
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], r.stderr


def test_camera_fits_the_whole_box():
    bounds = np.array([[-1.0, 0.0, -0.5], [3.0, 1.0, 0.5]])
    for camera in ("iso", "front", "side", "top", parse_camera("1,-2,0.5")):
        position, focal, up = fit_camera(bounds, camera, (400, 200))
        view = np.subtract(focal, position)
        view /= np.linalg.norm(view)
        right = np.cross(view, up)
        right /= np.linalg.norm(right)
        screen_up = np.cross(right, view)
        corners = np.array([[x, y, z] for x in bounds[:, 0] for y in bounds[:, 1] for z in bounds[:, 2]]) - position
        depth = corners @ view
        tan_v = np.tan(np.radians(15))
        assert (depth > 0).all()
        assert (np.abs(corners @ screen_up) / depth <= tan_v).all()
        assert (np.abs(corners @ right) / depth <= 2 * tan_v).all()
        assert np.dot(screen_up, [0, 1, 0]) > 0 or camera == "top"  # +y is up on screen


def test_parse_size():
    assert parse_size("1280x720") == (1280, 720)
