"""softbody converge: a scene at a series of resolutions, each measured against the finest."""
import numpy as np
import pytest
from conftest import ROOT  # noqa: F401  (the tests' conftest, for the guard)

from softbody.cli import main
from softbody.sweeps.converge import converge, parse_vary, parse_varies, spacing
from softbody.sweeps.spec import SweepError

HANG = """[simulation]
duration = 3.0
integrator = "implicit_euler"
dt = 0.01
precision = "f64"

[[body]]
name = "rope"
type = "rope"
start = [0.0, 0.0, 0.0]
end = [0.0, -1.0, 0.0]
nodes = 9
pin = "start"
{springs}

[[probe]]
name = "tip"
body = "rope"
node = -1
"""
MATERIAL = "material = { linear_density = 0.1, axial_stiffness = 50.0, damping_time = 0.05 }"
RAW = "mass = 0.1\nstiffness = 200.0\ndamping = 2.0"


def study(tmp_path, springs, name):
    scene = tmp_path / f"{name}.toml"
    scene.write_text(HANG.format(springs=springs))
    return converge(scene, "body.rope.nodes=3,5,9,17", {"tip": "probe.tip.y.final"}, 1e-4, out=tmp_path / name,
                    workers=2)


def test_a_material_rope_is_converged_at_the_coarsest_resolution_and_raw_springs_are_not(tmp_path):
    material = study(tmp_path, MATERIAL, "material")
    assert list(material.table["status"]) == ["ok"] * 4
    assert material.table["error"].max() < 1e-9  # the static stretch is exact at any node count
    assert material.best["body.rope.nodes"] == 3 and material.chart.exists()
    raw = study(tmp_path, RAW, "raw")
    assert raw.best is None  # equal per-spring k: a different rope at every node count
    errors = list(raw.table["error"])
    # the drop grows as k h (EA) falls: it never settles to one value, however fine
    assert errors[0] > errors[1] > errors[2] > 1e-3 and errors[3] == 0.0


def test_vary_and_spacing_parse():
    assert parse_vary("body.sheet.resolution=[9,9],[17,17]") == ("body.sheet.resolution", [[9, 9], [17, 17]])
    assert spacing("simulation.dt", 1e-3) == 1e-3 and spacing("body.r.nodes", 11) == 0.1
    with pytest.raises(SweepError, match="at least two values"):
        parse_vary("body.r.nodes=5")
    both = parse_varies("body.sheet.resolution=[9,9],[17,17]; simulation.dt=2e-3,1e-3")
    assert both == {"body.sheet.resolution": [[9, 9], [17, 17]], "simulation.dt": [2e-3, 1e-3]}
    with pytest.raises(SweepError, match="as many values each, got body.r.nodes: 2, simulation.dt: 3"):
        parse_varies("body.r.nodes=5,9;simulation.dt=1e-3,5e-4,2.5e-4")


def test_bad_vary_is_one_line_and_exit_2(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(HANG.format(springs=MATERIAL))
    rc = main(["converge", str(scene), "--vary", "body.rope.nodes", "--metric", "tip=probe.tip.y.final",
               "--tolerance", "1e-3", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "expected KEY=V1,V2" in err[0]


DRAPE = ROOT / "examples" / "sweeps" / "cloth_drape.toml"


def drape_metrics():
    import sys

    sys.path.insert(0, str(DRAPE.parent))
    try:
        from cloth_profile import METRICS
    finally:
        sys.path.remove(str(DRAPE.parent))
    return METRICS


def test_the_material_cloth_drape_converges_and_equal_per_spring_k_does_not(tmp_path):
    """The drape of examples/sweeps/cloth_drape.toml at 5, 9 and 17 nodes a side, the same material: the centre-line
    profile's error against 17 x 17 falls, and only 9 x 9 is within 2 mm; the 9 x 9 mesh with the 5 x 5 model's
    springs (bending rigidity B (h / h_5)^2) is further from the 17 x 17 material run than
    the material 9 x 9 is."""
    import softbody

    metrics = drape_metrics()
    sweep = tmp_path / "equal_k.toml"
    sweep.write_text(f'scene = "{DRAPE.as_posix()}"\n[set]\n"body.sheet.material.bending_rigidity" = 0.0125\n'
                     '[grid]\n"body.sheet.resolution" = [[9, 9]]\n[metrics]\n'
                     + "".join(f'{k} = "{v}"\n' for k, v in metrics.items()))
    res = converge(DRAPE, "body.sheet.resolution=[5,5],[9,9],[17,17]", metrics, 2e-3, out=tmp_path / "material",
                   workers=2)
    row = softbody.sweep(sweep, out=tmp_path / "equal_k", workers=1).iloc[0]
    error = list(res.table["error"])
    assert error[0] > 1.3 * error[1] > 0 and error[2] == 0.0, error  # measured 2.48 and 1.64 mm
    assert res.best["body.sheet.resolution"] == "[9, 9]", res
    ref = res.table.iloc[-1]
    equal = float(np.sqrt(np.mean([(row[k] - ref[k]) ** 2 for k in metrics])))
    assert row.status == "ok" and equal > 2 * error[1], (equal, error)  # measured 6.1 mm against 1.6 mm
