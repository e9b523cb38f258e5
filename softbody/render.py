"""Pictures of a written run: PNG frames and an MP4 or GIF movie from a ``.pvd`` series.

The renderer reads only the files a run wrote (``<scene>.pvd``, ``frames/*.vtu``, and
``rigids.csv`` and ``summary.json`` beside them); the physics never imports it.  Rendering is
off-screen pyvista (EGL where no display is set).  Datasets with point data ``velocity`` are soft
bodies, coloured by any point array the frames carry (``speed``, velocity's magnitude in m/s, the
default; ``stretch``, the mean spring strain l / l0 - 1 at each node; ``penetration``, m; any
vector array by its magnitude) with a scalar bar titled in the array's unit, or, with
``color = "body"``, each in a colour of its own with a legend naming the bodies.  Rigid bodies
(the names the run's ``rigids.csv`` lists) always take a colour of their own; the rest are
colliders, drawn neutral grey.  Body colours come from Okabe and Ito's colour-blind-safe palette,
in the order the bodies appear in the ``.pvd`` (soft ones, then rigid ones), so a body keeps its
colour from one colour mode to the next.  One camera serves every frame: it looks at the bounds
of the whole animation (bodies and colliders over all frames, flat shapes such as floor planes
left out of the fit), with the scene's up on screen: -gravity (``summary.json``'s ``gravity``),
+y without gravity, or the ``up`` asked for.  The named cameras are placed relative to that up as
they are for a y-up scene (``front`` looks along -z there, along +y for a z-up scene).
"""
from __future__ import annotations

import csv
import json
import math
import os
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Set, Tuple

import numpy as np

from .io.pvd import POINT_DATA_UNITS
from .progress import Progress


def _pyvista():
    """pyvista, set up to render off screen when there is no display: through EGL, or OSMesa where EGL is
    missing, without probing for an X server (:func:`offscreen_window`).

    (Set when a render starts rather than when softbody is imported, so importing changes nothing.)
    """
    if not os.environ.get("DISPLAY") and sys.platform.startswith("linux"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", offscreen_window())
    import pyvista

    return pyvista


#: the system libraries each off-screen window needs (VTK's wheels load them at run time; pip installs none)
EGL_LIBS, EGL_VENDORS, OSMESA_LIBS = ("libEGL.so.1",), ("libEGL_mesa.so.0", "libEGL_nvidia.so.0"), \
    ("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")


def offscreen_window(loadable=None) -> str:
    """VTK's render window for pictures without a display: ``vtkEGLRenderWindow`` where the EGL loader and a
    driver for it (Mesa's or NVIDIA's) load, else ``vtkOSOpenGLRenderWindow`` where OSMesa does; neither is a
    RenderError naming the packages to install.  ``loadable(name)`` says whether a library loads (a test
    gives its own)."""
    loadable = loadable or _loadable
    if all(map(loadable, EGL_LIBS)) and any(map(loadable, EGL_VENDORS)):
        return "vtkEGLRenderWindow"
    if any(map(loadable, OSMESA_LIBS)):
        return "vtkOSOpenGLRenderWindow"
    raise RenderError("softbody render draws off screen through EGL or OSMesa and found neither (libEGL.so.1 with "
                      "libEGL_mesa.so.0, or libOSMesa.so): install the system's, for example `apt install libegl1 "
                      "libegl-mesa0 libgl1-mesa-dri` (Debian, Ubuntu) or `dnf install mesa-libEGL mesa-dri-drivers` "
                      "(Fedora), or render where a display is set (DISPLAY)")


def _loadable(name: str) -> bool:
    import ctypes

    try:
        ctypes.CDLL(name)
    except OSError:
        return False
    return True


#: camera name -> (direction from the scene's centre to the camera, view-up), for +y up; for another
#: up both are turned by the rotation taking +y to it (:func:`up_frame`)
CAMERAS = {"iso": ((1.0, 0.8, 1.4), (0.0, 1.0, 0.0)), "front": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
           "side": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)), "top": ((0.0, 1.0, 0.0), (0.0, 0.0, -1.0))}
AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
#: colour modes that are not point arrays; any other ``color`` names a point array of the soft bodies
MODES = ("none", "body")
#: point array -> colour map, for the arrays softbody writes (others: viridis, coolwarm when they change sign)
CMAPS = {"speed": "viridis", "stretch": "coolwarm"}
DIVERGING = ("stretch",)  # always a colour range symmetric about 0 (0 = at rest length)
COLOR_ARRAY = "_softbody_color"  # the scalars drawn: the asked array, a vector one by its length
MOVIE_SUFFIXES = (".mp4", ".gif")
BACKGROUND = "white"
BODY_COLOR = "sandybrown"  # soft bodies with color = "none"
COLLIDER_COLOR = "#8c8f96"  # neutral grey once lit (the light kit is warm), darker than the stretch map's middle
#: Okabe & Ito's colour-blind-safe palette (orange, sky blue, bluish green, yellow, blue,
#: vermillion, reddish purple, black): rigid bodies, and soft ones with color = "body", in turn
PALETTE = ("#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7", "#000000")
#: the colour range ends at this percentile of the values' distance from 0 (:func:`color_range`), taken over at
#: most RANGE_SAMPLES values of each body in each frame
RANGE_PERCENTILE, RANGE_SAMPLES = 95.0, 4096
LEGEND_ROWS = 20  # at most this many bodies named in the legend, then "+ N more"
VIEW_ANGLE = 30.0  # degrees, vertical


class RenderError(ValueError):
    """Bad render input (missing or unreadable series, bad option): one line, exit 2."""


@dataclass(frozen=True)
class RenderOptions:
    """How to draw: ``camera`` (a name of :data:`CAMERAS` or a direction (x, y, z) towards the
    camera), ``color`` (``"speed"``, ``"stretch"`` or any other point array of the soft bodies'
    frames, ``"none"`` or ``"body"``), ``size`` (width, height) in pixels and ``up`` (a vector
    shown upwards on screen, or an axis as :func:`parse_up` reads it, ``"z"``; None: the run's
    -gravity, +y without gravity)."""

    camera: object = "iso"
    color: str = "speed"
    size: Tuple[int, int] = (1280, 720)
    up: object = None


@dataclass
class Frame:
    """One time step of a series: time (s) and its datasets as (file, name)."""

    t: float
    parts: List[Tuple[Path, str]] = field(default_factory=list)


@dataclass
class RenderResult:
    """What :func:`render` wrote: PNG paths, the movie (or None), frames and wall seconds."""

    pngs: List[Path]
    movie: Optional[Path]
    frames: int
    seconds: float


def parse_size(text: str) -> Tuple[int, int]:
    """``"WxH"`` -> (W, H), each 16..8192 pixels; anything else is a :class:`RenderError`."""
    w, sep, h = text.lower().partition("x")
    if not (sep and w.isdigit() and h.isdigit() and 16 <= int(w) <= 8192 and 16 <= int(h) <= 8192):
        raise RenderError(f"--size {text!r}: expected WIDTHxHEIGHT in pixels, 16 to 8192 each, e.g. 1280x720")
    return int(w), int(h)


def parse_camera(text: str):
    """A camera name of :data:`CAMERAS`, or ``"x,y,z"``: a direction from the scene to the camera."""
    if text in CAMERAS:
        return text
    try:
        d = tuple(float(c) for c in text.split(","))
    except ValueError:
        d = ()
    if len(d) != 3 or not all(map(math.isfinite, d)) or math.hypot(*d) == 0:
        raise RenderError(f"--camera {text!r}: expected one of {', '.join(CAMERAS)} or a non-zero direction x,y,z")
    return d


def parse_up(text: str) -> Tuple[float, float, float]:
    """``x``, ``y``, ``z`` (optionally signed: ``-z``) or ``"x,y,z"``: the direction shown upwards."""
    sign, axis = (-1.0, text[1:]) if text.startswith("-") else (1.0, text.lstrip("+"))
    if axis in AXES:
        return tuple(sign * c for c in AXES[axis])
    try:
        d = tuple(float(c) for c in text.split(","))
    except ValueError:
        d = ()
    if len(d) != 3 or not all(map(math.isfinite, d)) or math.hypot(*d) == 0:
        raise RenderError(f"--up {text!r}: expected x, y, z (or -x, -y, -z) or a non-zero vector x,y,z")
    return d


def _summary(pvd, key: str):
    """``key`` of the ``summary.json`` beside ``pvd``; None without one (a run still going, or written
    before softbody recorded that key)."""
    try:
        return json.loads((Path(pvd).parent / "summary.json").read_text()).get(key)
    except (OSError, ValueError, AttributeError):
        return None


def run_up(pvd) -> np.ndarray:
    """The up of the run that wrote ``pvd``: -gravity from its ``summary.json``, normalised; +y
    where there is no gravity, or no summary saying."""
    try:
        g = np.asarray(_summary(pvd, "gravity"), dtype=np.float64)
    except (ValueError, TypeError):
        g = np.zeros(3)
    if g.shape != (3,) or not np.isfinite(g).all() or not np.linalg.norm(g) > 0:
        return np.array(AXES["y"])
    return -g / np.linalg.norm(g)


def up_frame(up) -> np.ndarray:
    """The rotation (3, 3) taking +y to the unit vector along ``up`` by the shortest turn (half a turn
    about x for -y): it places the y-up :data:`CAMERAS` for that up."""
    u = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    c = u[1]
    if c < -1.0 + 1e-9:
        return np.diag([1.0, -1.0, -1.0])
    v = np.cross(AXES["y"], u)
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def read_series(pvd) -> List[Frame]:
    """The frames a ``.pvd`` collection lists, in time order, with paths resolved."""
    pvd = Path(pvd)
    try:
        root = ET.parse(pvd).getroot()
    except FileNotFoundError:
        raise RenderError(f"{pvd}: file not found") from None
    except (OSError, ET.ParseError) as e:
        raise RenderError(f"{pvd}: not a readable .pvd collection ({e})") from None
    frames: Dict[float, Frame] = {}
    for ds in root.iter("DataSet"):
        try:
            t = float(ds.get("timestep", 0))
            file = pvd.parent / ds.attrib["file"]
        except (KeyError, ValueError):
            raise RenderError(f"{pvd}: DataSet entries need a file and a numeric timestep") from None
        frames.setdefault(t, Frame(t)).parts.append((file, ds.get("name", file.stem)))
    if not frames:
        raise RenderError(f"{pvd}: lists no datasets")
    return [frames[t] for t in sorted(frames)]


def rigid_names(pvd) -> Set[str]:
    """Names of the rigid bodies of the run that wrote ``pvd``: those its ``rigids.csv`` (next to
    the ``.pvd``) lists at its first time; empty without one.  A rigid body's frames carry no
    point data, so this is what tells it from a moving collider."""
    names: Set[str] = set()
    try:
        with open(Path(pvd).parent / "rigids.csv", newline="") as f:
            rows = csv.reader(f)
            header = next(rows)
            ti, ni = header.index("t"), header.index("name")
            first = None
            for row in rows:
                if first is None:
                    first = row[ti]
                elif row[ti] != first:
                    break
                names.add(row[ni])
    except (OSError, StopIteration, ValueError, IndexError):
        return set()
    return names


def scene_colors(pvd) -> Dict[str, str]:
    """Name -> colour of what the scene gave a ``color`` (``summary.json``'s ``colors``; none without it)."""
    given = _summary(pvd, "colors")
    return {str(k): str(v) for k, v in given.items()} if isinstance(given, dict) else {}


def body_colors(frames: List[Frame], soft: Set[str], rigid: Set[str], given=None) -> Dict[str, str]:
    """Name -> colour: the scene's own (``given``, a collider's too), and for the other bodies a :data:`PALETTE`
    colour in turn, in the order they first appear."""
    given = dict(given or {})
    order: List[str] = []
    for frame in frames:
        for _, name in frame.parts:
            if (name in soft or name in rigid) and name not in order and name not in given:
                order.append(name)
    return {**given, **{name: PALETTE[i % len(PALETTE)] for i, name in enumerate(order)}}


def _read(file: Path, color: Optional[str]):
    """The dataset in ``file``; a soft body's gets ``speed`` and, with ``color``, :data:`COLOR_ARRAY`."""
    pv = _pyvista()

    if not file.is_file():
        raise RenderError(f"{file}: frame file not found")
    try:
        mesh = pv.read(file)
    except Exception as e:  # a damaged frame names itself; VTK raises many kinds
        raise RenderError(f"{file}: cannot read frame ({e})") from None
    if _is_body(mesh):
        mesh.point_data["speed"] = np.linalg.norm(mesh.point_data["velocity"], axis=1)
        if color is not None:
            mesh.point_data[COLOR_ARRAY] = _color_values(mesh, file, color)
    return mesh


def _color_values(mesh, file: Path, color: str) -> np.ndarray:
    """Point array ``color`` of a soft body's dataset, a vector one by its length; a name the
    dataset lacks is a RenderError naming the arrays it has."""
    if color not in mesh.point_data:
        have = sorted(k for k in mesh.point_data.keys() if k != COLOR_ARRAY)
        raise RenderError(f"--color {color!r}: {file.name} has no point array of that name; the frames carry "
                          f"{', '.join(have)} (or use --color {' or '.join(MODES)})")
    values = np.asarray(mesh.point_data[color], dtype=np.float64)
    return np.linalg.norm(values.reshape(len(values), -1), axis=1) if values.ndim > 1 else values


def color_title(color: str, vector: bool) -> str:
    """The scalar bar's title: the array's name ("name magnitude" for a vector's length) and its unit."""
    unit = {**POINT_DATA_UNITS, "speed": "m/s"}.get(color)
    name = f"{color} magnitude" if vector else color
    return f"{name} ({unit})" if unit else name


def _is_body(mesh) -> bool:
    return "velocity" in mesh.point_data


def _is_flat(mesh) -> bool:
    extent = np.ptp(np.asarray(mesh.points), axis=0) if mesh.n_points else np.zeros(3)
    return extent.min() <= 1e-9 * max(extent.max(), 1e-300)


def scan(frames: List[Frame], color: Optional[str], soft: Optional[Set[str]] = None):
    """Bounds (2, 3) of everything drawn and fitted over all frames, the colour range (for point
    array ``color``) and whether that array is a vector; the names of the soft bodies (datasets
    with ``velocity``) are added to ``soft``."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    samples: List[np.ndarray] = []  # of each soft body's values in each frame, at most RANGE_SAMPLES
    vector, seen = False, set()
    for frame in frames:
        for file, name in frame.parts:
            if file in seen:  # a static collider is listed in every frame
                continue
            seen.add(file)
            mesh = _read(file, color)
            if soft is not None and _is_body(mesh):
                soft.add(name)
            if mesh.n_points and (_is_body(mesh) or not _is_flat(mesh)):
                pts = np.asarray(mesh.points)
                lo, hi = np.minimum(lo, pts.min(0)), np.maximum(hi, pts.max(0))
            if _is_body(mesh) and color is not None and mesh.n_points:
                values = np.asarray(mesh.point_data[COLOR_ARRAY], dtype=np.float64)
                samples.append(values[::-(-len(values) // RANGE_SAMPLES)])
                vector = vector or np.ndim(mesh.point_data[color]) > 1
    if not np.isfinite(lo).all():
        lo, hi = -np.ones(3), np.ones(3)
    return np.stack([lo, hi]), color_range(color, np.concatenate(samples) if samples else np.zeros(0)), vector


def color_range(color: Optional[str], values: np.ndarray) -> Tuple[float, float]:
    """The colour map's range over ``values`` (of every frame): from 0 to the values' RANGE_PERCENTILE-th
    percentile of distance from 0 (a few fast nodes, such as a flag's flapping corner, would leave the rest
    of the picture in the map's first colour), symmetric about 0 for a :data:`DIVERGING` array or one that
    changes sign.  Values beyond it take the map's end colour."""
    values = values[np.isfinite(values)]
    if not values.size:
        return 0.0, 1.0
    far = max(float(np.percentile(np.abs(values), RANGE_PERCENTILE)), 1e-6)
    if color in DIVERGING or values.min() < 0 < values.max():
        return -far, far
    return (0.0, far) if values.min() >= 0 else (-far, 0.0)


def fit_camera(bounds: np.ndarray, camera, size: Tuple[int, int], up=AXES["y"]):
    """(position, focal point, view-up) showing the box ``bounds`` whole from ``camera`` with ``up``
    upwards on screen (a named camera is turned with the up, see :func:`up_frame`)."""
    turn = up_frame(up)
    if isinstance(camera, str):
        direction, up = (turn @ np.asarray(v) for v in CAMERAS[camera])
    else:
        direction, up = camera, turn @ np.asarray(AXES["y"])
    d = np.asarray(direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    if abs(d @ up) > 0.99:  # looking along the up: screen-up is the front's -z (as for the top camera)
        up = turn @ np.array([0.0, 0.0, -1.0 if d @ up > 0 else 1.0])
    right = np.cross(-d, up)
    right /= np.linalg.norm(right)
    screen_up = np.cross(right, -d)
    centre = bounds.mean(axis=0)
    corners = np.array([[bounds[i, 0], bounds[j, 1], bounds[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    rel = corners - centre
    tan_v = math.tan(math.radians(VIEW_ANGLE / 2))
    tan_h = tan_v * size[0] / size[1]
    # every corner inside the view frustum: its distance along the view axis covers its offsets
    need = rel @ d + np.maximum(np.abs(rel @ screen_up) / tan_v, np.abs(rel @ right) / tan_h)
    distance = 1.08 * max(float(need.max()), 1e-6)
    return tuple(centre + distance * d), tuple(centre), tuple(float(c) for c in up)


@dataclass
class Look:
    """How a series is drawn: the bounds to fit (2, 3), the point array soft bodies are coloured by
    (or None), its colour map, range and scalar bar title, the body colours, the rigid bodies' names
    and whether every body takes its own colour."""

    bounds: np.ndarray
    array: Optional[str]
    cmap: str
    clim: Tuple[float, float]
    title: Optional[str]
    colors: Dict[str, str]
    rigid: Set[str]
    soft: Set[str]
    by_body: bool


def _look(pvd: Path, frames: List[Frame], color: str) -> Look:
    """The :class:`Look` of ``frames`` for the colour mode or point array ``color`` (read through once)."""
    array = None if color in MODES else color
    soft: Set[str] = set()
    bounds, clim, vector = scan(frames, array, soft)
    if array is not None and array != "speed" and not soft:
        raise RenderError(f"--color {array!r}: {pvd.name} has no soft bodies to colour by a point array "
                          f"(use --color {' or '.join(MODES)})")
    rigid = rigid_names(pvd) - soft
    return Look(bounds=bounds, array=array, cmap=CMAPS.get(array, "coolwarm" if clim[0] < 0 else "viridis"),
                clim=clim, title=color_title(array, vector) if array is not None else None,
                colors=body_colors(frames, soft, rigid, scene_colors(pvd)), rigid=rigid, soft=soft,
                by_body=color == "body")


def render(pvd, png_dir=None, movie=None, options: RenderOptions = RenderOptions(),
           progress: bool = False) -> RenderResult:
    """Render every frame of a ``.pvd`` series to PNGs in ``png_dir`` and/or a ``movie``.

    Parameters
    ----------
    pvd : path of the ``<scene>.pvd`` a run wrote
    png_dir : folder for ``<scene>_<frame>.png`` (created), or None
    movie : ``.mp4`` (imageio-ffmpeg, H.264) or ``.gif`` (imageio) path, or None
    options : camera, colouring and picture size
    progress : show a progress bar on stderr (for renders longer than a second)

    Examples
    --------
    >>> import softbody
    >>> from softbody.render import render
    >>> result = softbody.run("examples/hanging_rope.toml", out="out/rope")
    >>> render("out/rope/hanging_rope.pvd", png_dir="out/rope/png").frames
    61
    """
    import imageio.v2 as imageio
    pv = _pyvista()

    start = time.perf_counter()
    pvd = Path(pvd)
    _check(options, movie)
    up = run_up(pvd) if options.up is None else parse_up(options.up if isinstance(options.up, str)
                                                           else ",".join(map(str, options.up)))
    frames = read_series(pvd)
    look = _look(pvd, frames, options.color)

    plotter = pv.Plotter(off_screen=True, window_size=list(options.size))
    plotter.set_background(BACKGROUND)
    plotter.camera.view_angle = VIEW_ANGLE
    plotter.camera_position = fit_camera(look.bounds, options.camera, options.size, up)
    shown: Dict[str, object] = {}  # dataset name -> the mesh on screen, refilled every frame
    named = {n: c for n, c in look.colors.items() if n in look.soft or n in look.rigid}  # bodies, not colliders
    if look.by_body and named:
        _legend(plotter, named)

    pngs: List[Path] = []
    if png_dir is not None:
        png_dir = Path(png_dir)
        png_dir.mkdir(parents=True, exist_ok=True)
    movie = Path(movie) if movie is not None else None
    writer = _movie_writer(movie, _frame_rate(frames)) if movie is not None else None
    stem = pvd.stem
    bar = Progress() if progress else None
    try:
        for n, frame in enumerate(frames):
            for file, name in frame.parts:
                mesh = _read(file, look.array)
                if name in shown:
                    shown[name].copy_from(mesh)
                else:
                    shown[name] = mesh
                    _add(plotter, mesh, look.colors.get(name) if look.by_body or name not in look.soft else None, look)
            plotter.renderer.reset_camera_clipping_range()
            plotter.render()
            image = plotter.screenshot(return_img=True)
            if png_dir is not None:
                path = png_dir / f"{stem}_{n:05d}.png"
                imageio.imwrite(path, image)
                pngs.append(path)
            if writer is not None:
                writer.append_data(image)
            if bar is not None:
                bar.show((n + 1) / len(frames), f"frame {n + 1}/{len(frames)}", n + 1, "frames")
    finally:
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
        plotter.close()
    return RenderResult(pngs=pngs, movie=movie, frames=len(frames), seconds=time.perf_counter() - start)


def _check(options: RenderOptions, movie) -> None:
    """An empty colour or a bad movie suffix is a RenderError (one line), before anything is read."""
    if not options.color:
        raise RenderError(f"--color {options.color!r}: expected a point array (speed, stretch, ...) or "
                          f"{' or '.join(MODES)}")
    if movie is not None and Path(movie).suffix.lower() not in MOVIE_SUFFIXES:
        raise RenderError(f"--movie {movie}: expected a file ending in {' or '.join(MOVIE_SUFFIXES)}")


def _movie_writer(movie: Path, fps: float):
    """An imageio writer: MP4 through imageio-ffmpeg (H.264), or a looping GIF."""
    import imageio.v2 as imageio

    movie.parent.mkdir(parents=True, exist_ok=True)
    if movie.suffix.lower() == ".mp4":
        return imageio.get_writer(movie, fps=fps, macro_block_size=2)
    return imageio.get_writer(movie, mode="I", duration=1000.0 / fps, loop=0)


def _add(plotter, mesh, color, look: "Look") -> None:
    """Draw one dataset: in ``color`` if given (a rigid body, a collider the scene gave a colour, or any body
    with color = "body"), else a collider grey, a soft body by ``look.array``'s values (or sandy brown without
    one)."""
    if not _is_body(mesh):
        plotter.add_mesh(mesh, color=color or COLLIDER_COLOR)
    elif color is not None or look.array is None:
        plotter.add_mesh(mesh, color=color or BODY_COLOR, line_width=4, point_size=10, render_points_as_spheres=True)
    else:
        plotter.add_mesh(mesh, scalars=COLOR_ARRAY, cmap=look.cmap, clim=look.clim, line_width=4, point_size=10,
                         render_points_as_spheres=True,
                         scalar_bar_args=_bar_args(look.title, plotter.window_size[1]))


def _bar_args(title: str, height: int) -> dict:
    """A horizontal scalar bar at the bottom middle, its title and labels sized to the picture's height;
    the title's second (empty) line lifts it clear of the labels, which VTK puts on the same side."""
    return {"title": title + "\n", "color": "black", "vertical": False, "position_x": 0.3, "position_y": 0.02,
            "width": 0.4, "height": 0.12, "fmt": "%.3g", "n_labels": 3,
            "title_font_size": max(8, round(0.036 * height)), "label_font_size": max(8, round(0.032 * height))}


def _legend(plotter, colors: Dict[str, str]) -> None:
    """A legend in the top right corner naming each body (black text) beside a swatch of its colour."""
    pv = _pyvista()

    names = list(colors)
    if len(names) > LEGEND_ROWS:
        rows = [(n, colors[n]) for n in names[:LEGEND_ROWS - 1]] + [(f"+ {len(names) - LEGEND_ROWS + 1} more", "white")]
    else:
        rows = [(n, colors[n]) for n in names]
    w, h = plotter.window_size
    row = min(max(16.0, 0.04 * h), 0.9 * h / len(rows))  # pixels a line: readable in small pictures too
    longest = max(len(name) for name, _ in rows)
    width, height = min(row * (1.5 + 0.6 * longest), 0.4 * w) / w, row * len(rows) / h
    legend = plotter.add_legend([list(r) for r in rows], bcolor="white", size=(width, height), face="rectangle",
                                background_opacity=0.8)
    for i, (_, color) in enumerate(rows):  # the swatch carries the colour, so the text can stay black
        swatch = pv.wrap(legend.GetEntrySymbol(i)).copy()
        swatch.cell_data["rgb"] = np.tile(np.array(pv.Color(color).int_rgb, dtype=np.uint8), (swatch.n_cells, 1))
        swatch.cell_data.active_scalars_name = "rgb"
        legend.SetEntrySymbol(i, swatch)
        legend.SetEntryColor(i, -1.0, -1.0, -1.0)
    legend.SetScalarVisibility(True)
    legend.GetEntryTextProperty().SetColor(0.0, 0.0, 0.0)
    legend.SetPosition(1.0 - width - 0.02, 1.0 - height - 0.02)  # pyvista's loc places by the height
    legend.SetPosition2(width, height)


def _frame_rate(frames: List[Frame]) -> float:
    """Frames per second of the movie: one frame per simulated frame interval, in real time."""
    if len(frames) < 2:
        return 30.0
    return float(1.0 / np.median(np.diff([f.t for f in frames])))
