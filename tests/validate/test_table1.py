"""The Table 1 check (validate.table1): rows found from the cameras, agreement with the general
solver on exact correspondences, and on real POV-Ray renders of the concentric and
parallel-perspective scenarios (the session's CI-size run); a wrong row parameter must fail."""

import numpy as np
import pytest

import scenes
from pushbroom import (
    ConcentricMosaic,
    CrossedSlits,
    General6DOF,
    ParallelPerspective,
    Polycentric,
    PushbroomCamera,
    VerticalViewPlane,
    VerticalViewPlane4DOF,
)
from validate.checks import check_pair
from validate.pipeline import load_pair
from validate.synthetic import synthetic_pair
from validate.table1 import Table1Row, evaluate, table1_row, worst_relative

SCENARIOS = scenes.SCENARIOS_DIR
TURN = 2 * np.pi / 360


def _cameras(traj1, traj2, f=(120.0, 130.0), height=(200, 220)):
    return (
        PushbroomCamera(f=f[0], height=height[0], trajectory=traj1),
        PushbroomCamera(f=f[1], height=height[1], trajectory=traj2),
    )


def _exact(cam1, cam2, points):
    """(u1, v1, u2, depth1) of the points seen exactly once by each camera."""
    rows = []
    for p in points:
        o1, o2 = cam1.project(p[None]), cam2.project(p[None])
        if o1.visible.sum() == 1 and o2.visible.sum() == 1:
            a, b = np.flatnonzero(o1.visible)[0], np.flatnonzero(o2.visible)[0]
            rows.append((o1.u[a], o1.v[a], o2.u[b], o1.depth[a], p[2], o2.v[b]))
    return np.array(rows)


def _ring(n=60, seed=0):
    rng = np.random.default_rng(seed)
    angle, radius = rng.uniform(-np.pi, np.pi, n), rng.uniform(3.0, 8.0, n)
    return np.column_stack([radius * np.sin(angle), rng.uniform(-1, 1, n), radius * np.cos(angle)])


ROWS = {
    "concentric": (
        ConcentricMosaic(360, radius=0.5, tau=0.2, xi_rate=TURN),
        ConcentricMosaic(360, radius=0.5, tau=-0.2, xi_rate=TURN),
    ),
    # camera 1 off the origin: the check shifts the world (t_c = centre2 - centre1)
    "polycentric": (
        Polycentric(360, radius=0.5, tau=0.2, xi_rate=TURN, centre=[0.3, 0.1, -0.2]),
        Polycentric(360, radius=0.35, tau=-0.25, xi_rate=0.97 * TURN, xi0=0.4, centre=[0.6, -0.15, -0.4]),
    ),
    "parallel_perspective": (
        ParallelPerspective(300, velocity=[0.04, -0.001, 0.002], origin=[-6, 0, 0], phi=0.3),
        ParallelPerspective(300, velocity=[0.04, -0.001, 0.002], origin=[-6, 0, 0], phi=-0.3),
    ),
    "vertical_4dof": (
        VerticalViewPlane4DOF(
            300,
            offset=[0, 0.3, 0, -6, 0, 0],
            rate=[0, -0.001, 0, 0.04, 0, 0],
            amplitude=[0, 0.05, 0, 0.2, 0.2, 0.4],
            period=[300] * 6,
        ),
        VerticalViewPlane4DOF(
            300,
            offset=[0, -0.3, 0, -5.5, 0, -0.5],
            rate=[0, 0.001, 0, 0.04, 0, 0],
            amplitude=[0, 0.04, 0, 0.2, 0.1, 0.3],
            period=[250] * 6,
        ),
    ),
    # oblique second slits, one behind and one ahead: view planes not vertical, no slit shared
    "crossed_slits": (
        CrossedSlits(
            300,
            velocity=[0.03, 0.0, 0.001],
            origin=[-4.5, 0, 0],
            slit_point=[0.3, 0, -1.5],
            slit_direction=[0.1, 1, 0.05],
            side=-1,
        ),
        CrossedSlits(
            300,
            velocity=[0.028, 0.001, 0.002],
            origin=[-4.0, 0.1, 0.3],
            slit_point=[-0.4, 0, 2.0],
            slit_direction=[0, 1, 0.2],
        ),
    ),
}


@pytest.mark.parametrize("name", sorted(ROWS))
def test_each_row_is_found_and_agrees_with_the_general_solver_on_exact_correspondences(name):
    cam1, cam2 = _cameras(*ROWS[name])
    row, reason = table1_row(cam1, cam2)
    assert reason is None and row.row == name
    if name in ("concentric", "polycentric"):
        points = _ring()
    else:
        rng = np.random.default_rng(1)
        points = np.column_stack([rng.uniform(-4, 4, 80), rng.uniform(-1, 1, 80), rng.uniform(3, 9, 80)])
    exact = _exact(cam1, cam2, points)
    assert len(exact) >= 20
    values = evaluate(row, cam1, cam2, exact[:, 0], exact[:, 1], exact[:, 2])
    scale = exact[:, 3]
    assert np.max(np.abs(values["z_row"] - values["z_general"]) / np.maximum(np.abs(values["z_general"]), scale)) < 1e-9
    assert np.max(np.abs(values["z_row"] - exact[:, 4]) / scale) < 1e-8  # and the true depth
    assert np.max(np.abs(values["v2_row"] - exact[:, 5])) < 1e-6  # the observed row of image 2
    if name == "crossed_slits":
        assert row.parameters["shared_slit"] == "none"
        with pytest.raises(ValueError, match="v1: the crossed-slits depth needs the image-1 rows"):
            row.depth(cam1, cam2, exact[:, 0], exact[:, 2])
        # the row's own slits enter its closed forms: a slit 5 cm off disagrees with the solver
        wrong = row.replace(slit_point2=np.asarray(row.parameters["slit_point2"]) + [0.05, 0.0, 0.0])
        off = evaluate(wrong, cam1, cam2, exact[:, 0], exact[:, 1], exact[:, 2])
        assert np.max(np.abs(off["v2_row"] - off["v2_general"])) > 0.1  # px
        assert np.max(np.abs(off["z_row"] - off["z_general"]) / scale) > 1e-3


def test_pairs_outside_table_1_have_no_row_and_say_why():
    six = General6DOF(100, amplitude=[0.01, 0, 0.02, 0, 0, 0], rate=[0, 0, 0, 1, 0, 0])
    five = VerticalViewPlane(100, amplitude=[0.01, 0, 0, 0, 0, 0], rate=[0, 0, 0, 1, 0, 0])
    row, reason = table1_row(*_cameras(six, six))
    assert row is None and "psi is not 0" in reason
    row, reason = table1_row(*_cameras(five, five))
    assert row is None and "theta is not 0" in reason
    # asymmetric slits on one circle are polycentric, not concentric
    row, _ = table1_row(
        *_cameras(
            ConcentricMosaic(360, radius=0.5, tau=0.2, xi_rate=TURN),
            ConcentricMosaic(360, radius=0.5, tau=-0.1, xi_rate=TURN),
        )
    )
    assert row.row == "polycentric"
    record = check_pair(synthetic_pair()[0])  # 6 DOF
    assert record["table1"]["row"] is None and "psi" in record["table1"]["skipped"]
    assert not any(name.startswith("table1") for name in record["checks"])


def test_a_row_parameter_that_does_not_exist_is_refused():
    with pytest.raises(ValueError, match=r"parameters: \['radius'\] are not parameters of row 'concentric'"):
        Table1Row("concentric", {"R": 0.5, "tau": 0.2}).replace(radius=1.0)
    with pytest.raises(ValueError, match=r"row: expected one of"):
        Table1Row("cylindrical")


# --- on real renders ---------------------------------------------------------------------

#: The session's CI-size run (``ci_run``: every scenario under golden regression rendered with
#: the real POV-Ray at 480 x 180 and validated) has the concentric and parallel-perspective
#: pairs with their Table 1 checks; these tests read it instead of rendering the two scenarios
#: again at a size of their own (docs/bench.md, CI time, seventh round).


@pytest.fixture(scope="module")
def small_run(ci_run):
    """``(out, reports)``: the CI-size run's folder and, per scenario name, a report of that scenario alone."""
    out, report = ci_run
    reports = {}
    for name in ("concentric", "parallel"):
        (scenario,) = [s for s in report["scenarios"] if s["name"] == name]
        reports[name] = {**report, "scenarios": [scenario]}
    return out, reports


@pytest.mark.povray
@pytest.mark.parametrize("name, row", [("concentric", "concentric"), ("parallel", "parallel_perspective")])
def test_table_1_check_passes_on_real_renders(small_run, name, row):
    _, reports = small_run
    (scenario,) = reports[name]["scenarios"]
    assert scenario["table1"]["row"] == row and scenario["table1"]["skipped"] is None
    checks = scenario["checks"]
    for key in ("table1_truth", "table1_detected", "table1_detected_bound"):
        assert checks[key]["passed"], (key, checks[key])
        assert checks[key]["count"] == len(scenario["features"])  # every feature, both ways
    assert checks["table1_truth"]["worst"] < 1e-12
    for record in scenario["features"]:
        truth = record["table1"]["truth"]
        assert truth["z_general_m"] == pytest.approx(record["position"][2], rel=1e-9)


@pytest.mark.povray
@pytest.mark.parametrize("name, parameter", [("concentric", "tau"), ("parallel", "phi")])
def test_a_wrong_table_1_parameter_fails_the_check(small_run, name, parameter):
    out, reports = small_run
    (scenario,) = reports[name]["scenarios"]  # its sidecars, relative to out
    pair, _ = load_pair([out / path for path in scenario["sidecars"]])
    row, _ = table1_row(*pair.cameras)
    wrong = row.replace(**{parameter: -row.parameters[parameter]})  # the other slit's sign
    record = check_pair(pair, table1=wrong)
    assert not record["passed"]
    assert not record["checks"]["table1_truth"]["passed"]
    assert record["checks"]["table1_truth"]["worst"] > 1e-3
    assert all("table1_truth" in f["failures"] for f in record["features"])
    # the other checks do not depend on the row: they still pass
    assert record["checks"]["epipolar_truth"]["passed"] and record["checks"]["structure_truth"]["passed"]
    assert worst_relative(record["features"][0]["table1"]["truth"]) > 1e-3
