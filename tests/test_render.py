"""Rendering: pictures are the asked size and show the body, movies hold every frame, the scene's up is
up on screen, colours follow the asked point array, bad input is exit 2."""
import json
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest
from conftest import ROOT

from softbody.render import color_title, fit_camera, parse_camera, parse_size, parse_up, up_frame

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
                          cwd=ROOT, timeout=900)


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


RESTING = """
[simulation]
duration = 0.2
frame_rate = 10
[[body]]
name = "mat"
type = "cloth"
origin = [-0.3, 0.01, -0.3]
size = [0.6, 0.6]
resolution = [4, 4]
mass = 0.16
stiffness = 100.0
radius = 0.01
[[collider]]
name = "floor"
shape = "plane"
stiffness = 1000.0
damping = 3.0
"""


def test_frames_carry_penetration(tmp_path):
    """A mat resting on a floor: each node (0.01 kg) sinks m g / k = 9.81e-5 m into the floor's penalty
    springs (k = 1000 N/m), the frames say so, and --color penetration draws it in metres."""
    import pyvista as pv

    (tmp_path / "mat.toml").write_text(RESTING)
    r = softbody("run", tmp_path / "mat.toml", "--out", tmp_path / "run", "--quiet")
    assert r.returncode == 0, r.stderr
    depth = pv.read(tmp_path / "run" / "frames" / "mat_00002.vtu").point_data["penetration"]
    np.testing.assert_allclose(depth, 0.01 * 9.81 / 1000.0, rtol=1e-3)
    np.testing.assert_allclose(pv.read(tmp_path / "run" / "frames" / "mat_00000.vtu").point_data["penetration"], 0,
                               atol=1e-9)  # placed touching
    r = softbody("render", tmp_path / "run" / "mat.pvd", "--png", tmp_path / "png", "--size", "96x64",
                 "--color", "penetration")
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("args, message", [
    (["missing.pvd"], "missing.pvd: file not found"),
    (["{pvd}", "--size", "12"], "--size '12': expected WIDTHxHEIGHT"),
    (["{pvd}", "--camera", "1,2"], "--camera '1,2': expected one of iso"),
    (["{pvd}", "--movie", "m.avi"], "--movie m.avi: expected a file ending in .mp4 or .gif"),
    (["{pvd}", "--up", "w"], "--up 'w': expected x, y, z"),
    (["{pvd}", "--up", "0,0,0"], "--up '0,0,0': expected x, y, z"),
    (["{pvd}", "--color", "presure"], "--color 'presure': sheet_00000.vtu has no point array of that name; the "
                                      "frames carry penetration, speed, stretch, velocity (or use --color none or body)"),
])
def test_bad_input_is_one_line_and_exit_2(run_dir, args, message):
    r = softbody("render", *[a.format(pvd=run_dir / "drop.pvd") for a in args])
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], r.stderr


@pytest.mark.parametrize("up", [(0, 1, 0), (0, 0, 1), (1, 0, 0), (0, -1, 0), (0.3, 0.2, 1.0)])
def test_camera_fits_the_whole_box(up):
    bounds = np.array([[-1.0, 0.0, -0.5], [3.0, 1.0, 0.5]])
    u = np.divide(up, np.linalg.norm(up))
    for camera in ("iso", "front", "side", "top", parse_camera("1,-2,0.5"), tuple(u)):
        position, focal, view_up = fit_camera(bounds, camera, (400, 200), up)
        view = np.subtract(focal, position)
        view /= np.linalg.norm(view)
        right = np.cross(view, view_up)
        right /= np.linalg.norm(right)
        screen_up = np.cross(right, view)
        corners = np.array([[x, y, z] for x in bounds[:, 0] for y in bounds[:, 1] for z in bounds[:, 2]]) - position
        depth = corners @ view
        tan_v = np.tan(np.radians(15))
        assert (depth > 0).all()
        assert (np.abs(corners @ screen_up) / depth <= tan_v).all()
        assert (np.abs(corners @ right) / depth <= 2 * tan_v).all()
        if camera in ("top", tuple(u)):  # looking down the up
            assert np.dot(view, u) == pytest.approx(-1)
        else:
            upright = u - np.dot(u, view) * view  # the up is up on screen: its projection is the screen's up
            np.testing.assert_allclose(screen_up, upright / np.linalg.norm(upright), atol=1e-9)
        if camera == "front":  # looks along -z for y up, along +y for z up
            assert np.dot(view, up_frame(up) @ [0, 0, -1]) == pytest.approx(1)


def test_up_frame_turns_y_to_the_up():
    for up, front in (((0, 1, 0), (0, 0, 1)), ((0, 0, 1), (0, -1, 0)), ((0, -1, 0), (0, 0, -1))):
        turn = up_frame(up)
        np.testing.assert_allclose(turn @ turn.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(turn) == pytest.approx(1)
        np.testing.assert_allclose(turn @ [0, 1, 0], up, atol=1e-12)
        np.testing.assert_allclose(turn @ [0, 0, 1], front, atol=1e-12)  # the front camera's side


def test_parse_up():
    assert parse_up("z") == (0, 0, 1) and parse_up("-x") == (-1, 0, 0) and parse_up("+y") == (0, 1, 0)
    assert parse_up("0,0.5,2") == (0, 0.5, 2)


def test_run_up_is_against_the_gravity_of_summary_json(tmp_path):
    from softbody.render import run_up

    pvd = tmp_path / "s.pvd"
    np.testing.assert_allclose(run_up(pvd), [0, 1, 0])  # no summary (a run still going): +y
    for gravity, up in (([0, 0, -9.81], [0, 0, 1]), ([3, 0, -4], [-0.6, 0, 0.8]), ([0, 0, 0], [0, 1, 0])):
        (tmp_path / "summary.json").write_text(json.dumps({"gravity": gravity}))
        np.testing.assert_allclose(run_up(pvd), up)
    (tmp_path / "summary.json").write_text(json.dumps({"scene": "s"}))  # written before gravity was recorded
    np.testing.assert_allclose(run_up(pvd), [0, 1, 0])


def test_color_titles_carry_units():
    assert color_title("speed", False) == "speed (m/s)"
    assert color_title("velocity", True) == "velocity magnitude (m/s)"
    assert color_title("stretch", False) == "stretch (l/l0 - 1)"
    assert color_title("pressure", False) == "pressure"  # an array softbody does not write: no unit known


def test_parse_size():
    assert parse_size("1280x720") == (1280, 720)


RIGID_SCENE = """
[simulation]
duration = 0.1
frame_rate = 30
[[collider]]
name = "floor"
shape = "plane"
[[collider]]
name = "block"
shape = "box"
center = [0.5, 0.15, 0.0]
half_extents = [0.15, 0.15, 0.15]
angular_velocity = [0.0, 0.5, 0.0]  # a moving collider: per-frame files without point data, as a rigid body's
[[rigid]]
name = "ball"
shape = "sphere"
radius = 0.15
mass = 1.0
position = [-0.5, 0.15, 0.0]
"""

TWO_SHEETS = """
[simulation]
duration = 0.1
frame_rate = 30
gravity = [0, 0, 0]
[[body]]
name = "left"
type = "cloth"
origin = [-1.0, 0.2, 0.0]
size = [0.8, 0.8]
resolution = [6, 6]
plane = "xy"
pin = "edge_top"
[[body]]
name = "right"
type = "cloth"
origin = [0.2, 0.2, 0.0]
size = [0.8, 0.8]
resolution = [6, 6]
plane = "xy"
pin = "edge_top"
"""


def pixel(pvd, point, camera, size):
    """(row, column) where ``point`` lands in a render of ``pvd`` from ``camera`` at ``size`` (w, h)."""
    from softbody.render import VIEW_ANGLE, read_series, scan

    bounds = scan(read_series(pvd), None)[0]
    position, focal, up = fit_camera(bounds, camera, size)
    view = np.subtract(focal, position)
    view /= np.linalg.norm(view)
    right = np.cross(view, up)
    right /= np.linalg.norm(right)
    screen_up = np.cross(right, view)
    rel = np.subtract(point, position)
    depth = rel @ view
    tan_v = np.tan(np.radians(VIEW_ANGLE / 2))
    x, y = rel @ right / depth / (tan_v * size[0] / size[1]), rel @ screen_up / depth / tan_v
    return int(round((1 - y) / 2 * size[1])), int(round((1 + x) / 2 * size[0]))


def chroma(rgb):
    return int(rgb.max() - rgb.min())


@pytest.fixture(scope="module")
def rigid_run(tmp_path_factory):
    """A rigid ball beside a turning box collider, run with ``--render`` and its report printed."""
    out = tmp_path_factory.mktemp("rigid")
    (out / "ball.toml").write_text(RIGID_SCENE)
    r = softbody("run", out / "ball.toml", "--out", out / "run", "--render", "--size", "160x120")
    assert r.returncode == 0, r.stderr
    return out / "run", r.stderr


def test_run_render_says_where_the_pictures_went(rigid_run):
    run, stderr = rigid_run
    line = [l for l in stderr.splitlines() if l.startswith("rendered")]
    assert len(line) == 1, stderr
    assert str(run / "png" / "ball_*.png") in line[0] and str(run / "ball.mp4") in line[0]
    assert (run / "png" / "ball_00000.png").is_file() and (run / "ball.mp4").is_file()


def test_run_render_quiet_prints_nothing(run_dir):
    r = softbody("run", run_dir.parent / "drop.toml", "--out", run_dir.parent / "quiet", "--quiet", "--render",
                 "--size", "64x48", "--set", "simulation.duration=0.05")
    assert r.returncode == 0 and r.stderr == "", r.stderr


@pytest.mark.parametrize("color", ["speed", "none", "body"])
def test_rigid_bodies_are_coloured_apart_from_colliders(rigid_run, tmp_path, color):
    run, _ = rigid_run
    size = (320, 240)
    r = softbody("render", run / "ball.pvd", "--png", tmp_path, "--size", "320x240", "--camera", "front",
                 "--color", color)
    assert r.returncode == 0, r.stderr
    image = imageio.imread(tmp_path / "ball_00000.png").astype(int)
    ball = image[pixel(run / "ball.pvd", (-0.5, 0.15, 0.0), "front", size)]
    block = image[pixel(run / "ball.pvd", (0.5, 0.15, 0.0), "front", size)]
    assert block.mean() < 240 and chroma(block) < 40, block  # the collider: neutral blue-grey, not background
    assert chroma(ball) > 80, ball  # the rigid body: a palette colour
    assert np.abs(ball - block).sum() > 120, (ball, block)


@pytest.fixture(scope="module")
def sheets_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sheets")
    (out / "sheets.toml").write_text(TWO_SHEETS)
    r = softbody("run", out / "sheets.toml", "--out", out / "run", "--quiet")
    assert r.returncode == 0, r.stderr
    return out / "run"


def test_color_body_gives_each_body_its_colour_and_a_legend(sheets_run, tmp_path):
    from softbody.render import PALETTE

    images = {}
    for color in ("body", "none"):
        r = softbody("render", sheets_run / "sheets.pvd", "--png", tmp_path / color, "--size", "320x240",
                     "--camera", "front", "--color", color)
        assert r.returncode == 0, r.stderr
        images[color] = imageio.imread(tmp_path / color / "sheets_00000.png").astype(int)
    size = (320, 240)
    image = images["body"]
    left = image[pixel(sheets_run / "sheets.pvd", (-0.6, 0.6, 0.0), "front", size)]
    right = image[pixel(sheets_run / "sheets.pvd", (0.6, 0.6, 0.0), "front", size)]
    assert np.abs(left - right).sum() > 120, (left, right)
    for seen, hex_ in ((left, PALETTE[0]), (right, PALETTE[1])):  # lit versions of the palette's first two
        want = np.array([int(hex_[i:i + 2], 16) for i in (1, 3, 5)])
        cos = seen @ want / (np.linalg.norm(seen) * np.linalg.norm(want))
        assert cos > 0.98, (seen, want)
    corner = (slice(0, 60), slice(220, 320))  # the legend, top right; the sheets lie lower and to the left
    assert (images["none"][corner] == 255).all()
    legend = images["body"][corner]
    assert (legend.sum(axis=2) < 200).sum() > 30  # black text
    assert all((np.abs(legend - np.array([int(h[i:i + 2], 16) for i in (1, 3, 5)])).sum(axis=2) < 30).sum() > 4
               for h in PALETTE[:2])  # a swatch of each body's colour


def test_the_scenes_colours_draw_rigid_bodies_and_colliders(tmp_path):
    """``color`` on a rigid body and on a collider (summary.json's ``colors``) is what the picture shows them in,
    lit: the ball white, the block blue; the floor, with none, stays the colliders' grey."""
    scene = RIGID_SCENE.replace('name = "ball"\n', 'name = "ball"\ncolor = "white"\n').replace(
        'name = "block"\n', 'name = "block"\ncolor = "#1030d0"\n')
    (tmp_path / "ball.toml").write_text(scene)
    r = softbody("run", tmp_path / "ball.toml", "--out", tmp_path / "run", "--quiet")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["colors"] == {"block": "#1030d0",
                                                                                   "ball": "white"}
    size = (320, 240)
    r = softbody("render", tmp_path / "run" / "ball.pvd", "--png", tmp_path / "png", "--size", "320x240",
                 "--camera", "front")
    assert r.returncode == 0, r.stderr
    image = imageio.imread(tmp_path / "png" / "ball_00000.png").astype(int)
    pvd = tmp_path / "run" / "ball.pvd"
    ball = image[pixel(pvd, (-0.5, 0.15, 0.0), "front", size)]
    block = image[pixel(pvd, (0.5, 0.15, 0.0), "front", size)]
    assert chroma(ball) < 30 and ball.mean() > 150, ball  # white, lit
    assert block[2] > block[0] + 60 and block[2] > block[1] + 40, block  # blue


def test_the_colour_range_ends_at_a_percentile_not_at_the_fastest_node():
    """A few fast nodes do not set the colour map's end (docs: RANGE_PERCENTILE); sign-changing values stay
    symmetric about 0, and no finite values give the default range."""
    from softbody.render import RANGE_PERCENTILE, color_range

    values = np.concatenate([np.linspace(0.0, 1.0, 990), np.full(10, 14.0)])
    lo, hi = color_range("speed", values)
    assert lo == 0.0 and hi == pytest.approx(np.percentile(values, RANGE_PERCENTILE)) and hi < 1.0
    far = np.percentile([0.2, 0.1, 0.05], RANGE_PERCENTILE)
    assert color_range("stretch", np.array([-0.2, 0.1, 0.05])) == pytest.approx((-far, far))
    assert color_range("speed", np.array([np.nan])) == (0.0, 1.0)


# A cloth pinned along one edge over a floor slab (a thin box, so the camera fits it whole), once
# with z up and once the same turned to y up (z-up (x, y, z) is y-up (x, z, -y)).
Z_UP = """
[simulation]
duration = 0.2
frame_rate = 10
gravity = [0, 0, -9.81]
[[body]]
name = "flap"
type = "cloth"
origin = [-0.5, -0.5, 0.5]
size = [1.0, 1.0]
resolution = [6, 6]
plane = "xy"
pin = "edge_left"
stiffness = 300.0
[[collider]]
name = "floor"
shape = "box"
center = [0.0, 0.0, -0.05]
half_extents = [0.8, 0.8, 0.05]
"""
Y_UP = (Z_UP.replace("gravity = [0, 0, -9.81]\n", "").replace("[-0.5, -0.5, 0.5]", "[-0.5, 0.5, -0.5]")
        .replace('"xy"', '"xz"').replace("[0.0, 0.0, -0.05]", "[0.0, -0.05, 0.0]")
        .replace("[0.8, 0.8, 0.05]", "[0.8, 0.05, 0.8]"))


@pytest.fixture(scope="module")
def up_runs(tmp_path_factory):
    """The z-up and y-up flap runs: {"z": run folder, "y": run folder}; the z-up one rendered by run --render."""
    out = tmp_path_factory.mktemp("up")
    runs = {}
    for axis, text in (("z", Z_UP), ("y", Y_UP)):
        (out / f"flap_{axis}.toml").write_text(text)
        render = ["--render", "--size", "320x240", "--color", "none", "--camera", "front"] if axis == "z" else []
        r = softbody("run", out / f"flap_{axis}.toml", "--out", out / axis, "--quiet", *render)
        assert r.returncode == 0, r.stderr
        runs[axis] = out / axis
    return runs


def picture(run, tmp_path, *args, frame=2):
    """Frame ``frame`` of ``softbody render`` of ``run`` (320 x 240, --color none) with ``args``."""
    pvd = next(run.glob("*.pvd"))
    png = tmp_path / f"png_{len(list(tmp_path.iterdir()))}"
    r = softbody("render", pvd, "--png", png, "--size", "320x240", "--color", "none", *args)
    assert r.returncode == 0, r.stderr
    return imageio.imread(png / f"{pvd.stem}_{frame:05d}.png").astype(int)


def floor_box(image):
    """(left, top, right, bottom) pixels of the grey floor: neutral grey, darker than the background, and
    so in a 5 x 5 square around (the cloth is sandy brown; seen edge-on it is a thin line of grey)."""
    grey = (image.max(axis=2) - image.min(axis=2) <= 5) & (image.mean(axis=2) < 200)
    inner = grey.copy()
    h, w = grey.shape
    for dr in range(-2, 3):
        for dc in range(-2, 3):
            inner[2:-2, 2:-2] &= grey[2 + dr:h - 2 + dr, 2 + dc:w - 2 + dc]
    rows, cols = np.nonzero(inner)
    assert len(rows) > 500, "no floor in the picture"
    return np.array([cols.min(), rows.min(), cols.max(), rows.max()])


@pytest.mark.parametrize("camera", ["iso", "front"])
def test_floor_is_horizontal_with_z_up_as_with_y_up(up_runs, tmp_path, camera):
    boxes = {}
    for axis, run in up_runs.items():
        image = picture(run, tmp_path, "--camera", camera)
        boxes[axis] = floor_box(image)
        width, height = boxes[axis][2:] - boxes[axis][:2]
        assert width > (3 if camera == "front" else 1.3) * height, (axis, boxes[axis])
    assert np.abs(boxes["z"] - boxes["y"]).max() <= 3, boxes  # the same picture, within a few pixels


def test_up_overrides_the_gravity(up_runs, tmp_path):
    run = up_runs["z"]
    auto, z = picture(run, tmp_path, "--camera", "front"), picture(run, tmp_path, "--camera", "front", "--up", "z")
    assert np.abs(auto - z).max() <= 2  # the default up is -gravity: +z here
    assert np.abs(auto - imageio.imread(run / "png" / "flap_z_00002.png")).max() <= 2  # and so with run --render
    left, top, right, bottom = floor_box(picture(run, tmp_path, "--camera", "front", "--up", "y"))
    assert right - left < 1.5 * (bottom - top), (left, top, right, bottom)  # +y up: the floor faces the camera
    left, top, right, bottom = floor_box(picture(up_runs["y"], tmp_path, "--camera", "front", "--up", "0,0,1"))
    assert right - left < 1.5 * (bottom - top), (left, top, right, bottom)


def test_color_by_a_vector_array_is_by_its_length(run_dir, tmp_path):
    """velocity's magnitude is speed: the same colours, only the scalar bar's title differs (in the bottom strip)."""
    images = {}
    for color in ("speed", "velocity"):
        r = softbody("render", run_dir / "drop.pvd", "--png", tmp_path / color, "--size", "320x240", "--color", color)
        assert r.returncode == 0, r.stderr
        images[color] = imageio.imread(tmp_path / color / f"drop_{FRAMES - 1:05d}.png").astype(int)
    differ = np.abs(images["speed"] - images["velocity"]).sum(axis=2) > 0
    rows = np.nonzero(differ.any(axis=1))[0]
    assert len(rows) and rows.min() > 240 * 0.75, rows  # the titles differ, nothing above them


def test_color_by_any_point_array(run_dir, tmp_path):
    """A point array softbody does not write ("pressure" = x, m, here) colours the body by its values:
    a diverging map as it changes sign, blue at -x, red at +x."""
    import shutil

    import pyvista as pv

    run = tmp_path / "run"
    shutil.copytree(run_dir, run)
    for vtu in (run / "frames").glob("sheet_*.vtu"):
        mesh = pv.read(vtu)
        mesh.point_data["pressure"] = mesh.points[:, 0]
        mesh.save(vtu)
    r = softbody("render", run / "drop.pvd", "--png", tmp_path / "png", "--size", "320x240", "--color", "pressure",
                 "--camera", "top")
    assert r.returncode == 0, r.stderr
    image = imageio.imread(tmp_path / "png" / "drop_00000.png").astype(int)
    west = image[pixel(run / "drop.pvd", (-0.45, 0.6, 0.0), "top", (320, 240))]
    east = image[pixel(run / "drop.pvd", (0.45, 0.6, 0.0), "top", (320, 240))]
    assert west[2] - west[0] > 60 and east[0] - east[2] > 60, (west, east)


def test_offscreen_window_is_egl_then_osmesa_else_one_line_naming_the_packages():
    """Without a display, pictures go through EGL (its loader and a driver), else OSMesa; a machine with
    neither gets one line naming what to install (pip installs neither: VTK's wheels load them at run time)."""
    from softbody.render import RenderError, offscreen_window

    have = lambda *names: (lambda name: name in names)  # noqa: E731
    assert offscreen_window(have("libEGL.so.1", "libEGL_mesa.so.0", "libOSMesa.so.8")) == "vtkEGLRenderWindow"
    assert offscreen_window(have("libEGL.so.1", "libOSMesa.so.8")) == "vtkOSOpenGLRenderWindow"  # no EGL driver
    with pytest.raises(RenderError) as err:
        offscreen_window(have("libEGL.so.1"))
    assert "\n" not in str(err.value) and "libegl-mesa0" in str(err.value) and "OSMesa" in str(err.value)
    assert offscreen_window() in ("vtkEGLRenderWindow", "vtkOSOpenGLRenderWindow")  # what the other tests render with
