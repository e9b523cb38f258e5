"""Issue 3's claims, measured by ``softbody validate --quick`` (run once, through the CLI)."""
import json
import subprocess
import sys

import pytest
from conftest import ROOT

METHODS = ["explicit_euler", "symplectic_euler", "verlet", "rk4", "implicit_euler"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("validate")
    r = subprocess.run([sys.executable, "-m", "softbody", "validate", "--quick", "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT, timeout=600)
    rows = json.loads((out / "validation.json").read_text())["rows"]
    return r, rows, out


def rows_of(rows, case, method=None):
    found = [r for r in rows if r["case"].startswith(case) and (method is None or r["method"] == method)]
    assert found, (case, method)
    return found


def test_validate_passes_and_prints_its_table(report):
    r, rows, out = report
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "case" in r.stdout and f"{len(rows)}/{len(rows)} passed" in r.stdout
    assert (out / "validation.csv").read_text().count("\n") == len(rows) + 1


@pytest.mark.parametrize("method", METHODS)
def test_convergence_order_on_the_oscillator(report, method):
    (row,) = rows_of(report[1], "oscillator convergence order", method)
    assert abs(row["error"]) <= 0.15 and row["passed"]  # measured order - expected order


@pytest.mark.parametrize("method,zeta,theory", [("symplectic_euler", 0.0, 2.0), ("verlet", 0.0, 2.0),
                                                ("rk4", 0.0, 2.828), ("symplectic_euler", 0.1, 1.81)])
def test_stability_limits_within_5_percent(report, method, zeta, theory):
    (row,) = rows_of(report[1], f"stability limit, zeta {zeta}", method)
    measured = float(row["note"].split("measured omega h ")[1].split(",")[0])
    assert measured == pytest.approx(theory, rel=0.05)


def test_explicit_euler_unstable_undamped_and_grows_by_one_plus_omega_h_squared(report):
    (row,) = rows_of(report[1], "stability limit, zeta 0.0", "explicit_euler")
    assert row["passed"] and row["note"] == "unstable at every omega h tried"
    growth = rows_of(report[1], "energy growth per step", "explicit_euler")
    assert all(abs(r["error"]) <= 1e-9 for r in growth)


def test_implicit_euler_stable_and_damps_by_the_formula(report):
    for row in rows_of(report[1], "stability limit", "implicit_euler"):
        assert row["passed"] and row["error"] >= 100  # stable at omega h = 100
    damping = rows_of(report[1], "numerical damping per step", "implicit_euler")
    assert len(damping) == 3 and all(abs(r["error"]) <= 0.02 for r in damping)


def test_stiff_cloth_needs_implicit_and_it_copes_at_1e_2(report):
    rows = rows_of(report[1], "stiff cloth, implicit", "implicit_euler")
    assert any(r["dt"] >= 1e-2 and r["passed"] for r in rows)
    limit = float(rows[0]["note"].split("explicit limit ")[1].split(" s")[0])
    assert limit < 1e-4  # the explicit methods would need dt below 1e-4


def test_penalty_contact_rows(report):
    for case in ("penalty restitution", "penalty peak penetration"):
        assert all(r["passed"] and abs(r["error"]) <= 0.01 for r in rows_of(report[1], case))


def test_chain_convergence_orders(report):
    for method in METHODS[1:]:
        (row,) = rows_of(report[1], "hanging chain convergence order", method)
        assert row["passed"]


@pytest.mark.parametrize("chart", ["work_precision", "stability", "energy", "contact"])
def test_charts_are_written(report, chart):
    from PIL import Image

    img = Image.open(report[2] / f"{chart}.png")
    import numpy as np

    assert img.size[0] > 500 and len(np.unique(np.asarray(img.convert("L")))) > 20  # not blank
