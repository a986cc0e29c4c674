"""``python -m benchmarks --quick`` runs and writes well-formed out/bench.{json,md} (not its timings).

The test runs it with ``--test-size`` (the stereo part at 216 x 81, not the quick run's 320 x 120):
the same code on a smaller pair.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.povray

ROOT = Path(__file__).resolve().parents[2]
CASES = {
    "plain",
    "plain_3x",
    "povray_aa",
    "povray_aa_same_threshold",
    "single_pass",
    "single_pass_3x3",
    "single_pass_adaptive",
    "slits",
    "slits_3x3",
    "slits_empty",
    "single_pass_empty",
    "plain_empty",
}


def _cost_ok(cost: dict) -> bool:
    return (
        all(
            isinstance(cost[k], float) and math.isfinite(cost[k]) and cost[k] >= 0
            for k in ("wall", "cpu", "cpu_self", "cpu_children")
        )
        and cost["wall"] > 0
    )


@pytest.fixture(scope="module")
def bench(tmp_path_factory, povray_executable, stereo_kernels):
    out = tmp_path_factory.mktemp("bench")
    result = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--quick", "--test-size", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads((out / "bench.json").read_text()), (out / "bench.md").read_text()


def test_machine_and_format(bench):
    data, _ = bench
    assert data["format"] == "pushbroom-bench" and data["version"] == 1 and data["quick"] is True
    stereo = data["parts"]["stereo"]
    assert data["test_size"] is True and (stereo["width"], stereo["height"]) == (216, 81)
    machine = data["machine"]
    assert machine["cores"] >= 1 and 1 <= machine["usable_cores"] <= machine["cores"]
    assert machine["povray_version"].startswith("3.")
    assert set(data["parts"]) == {"render", "stages", "project", "stereo"}


def test_render_cases_ratios_and_targets_are_consistent(bench):
    data, _ = bench
    render = data["parts"]["render"]
    for section in (render["fig4a"], render["expensive"], *render["width_sweep"]["rows"]):
        cases = section["cases"]
        assert set(cases) <= CASES and {"plain", "single_pass", "slits", "single_pass_adaptive"} <= set(cases)
        for name, case in cases.items():
            assert _cost_ok(case), name
            assert len(case["runs"]) >= 1 and all(_cost_ok(run) for run in case["runs"])
        for key, value in section["ratios"].items():
            name, limit = key.split(" / ")
            assert value["wall"] == pytest.approx(cases[name]["wall"] / cases[limit]["wall"], rel=2e-3, abs=2e-3)
            assert value["cpu"] == pytest.approx(cases[name]["cpu"] / cases[limit]["cpu"], rel=2e-3, abs=2e-3)
        for key, target in section["targets"].items():
            assert target["on"] == "cpu" and target["measured"] == section["ratios"][key]["cpu"]
            assert target["met"] == (target["measured"] <= target["target"])
        # the floors POV-Ray sets, from the cases measured beside them
        floors = section["floors"]
        if "slits_empty" in cases:
            slit_floor = (cases["slits_empty"]["cpu"] + cases["plain"]["cpu"]) / cases["single_pass"]["cpu"]
            assert floors["slits / single_pass"]["cpu"] == pytest.approx(slit_floor, rel=2e-3, abs=2e-3)
            assert section["targets"]["slits / single_pass"]["floor"] == floors["slits / single_pass"]["cpu"]
            assert 0 < cases["slits_empty"]["cpu"]
        if "single_pass_empty" in cases:  # the mesh camera's own POV-Ray work beyond a plain camera's
            extra = max(0.0, cases["single_pass_empty"]["cpu_children"] - cases["plain_empty"]["cpu_children"])
            floor = floors["single_pass / plain"]
            assert floor["cpu"] == pytest.approx(1 + extra / cases["plain"]["cpu"], rel=2e-3, abs=2e-3)
            # from the fields the floor is made of: a median's cpu is not its cpu_self + cpu_children
            # (each a median, each rounded), which at the quick sizes' ~0.03 s is beyond 2e-3
            with_python = (cases["plain"]["cpu_children"] + extra + cases["single_pass_empty"]["cpu_self"]) / cases[
                "plain"
            ]["cpu"]
            assert floor["with_python"] == pytest.approx(with_python, rel=2e-3, abs=2e-3)
            assert section["targets"]["single_pass / plain"]["floor"] == floor["cpu"]
            adaptive = floors["single_pass_adaptive / povray_aa"]  # + the centre run, two mesh-camera runs
            expected = (cases["povray_aa_same_threshold"]["cpu"] + cases["plain"]["cpu"] + 2 * extra) / cases[
                "povray_aa"
            ]["cpu"]
            assert adaptive["with_centre_run"] == pytest.approx(expected, rel=5e-3, abs=5e-3)
    assert [row["width"] for row in render["width_sweep"]["rows"]] == sorted(
        row["width"] for row in render["width_sweep"]["rows"]
    )
    quality = render["fig4a"]["adaptive_quality"]
    assert 0 < quality["supersampled_fraction"] <= 1 and quality["markers"] >= 1
    assert 0.9 <= quality["pixels_within_2_255"] <= 1


def test_stages_and_geometry(bench):
    data, _ = bench
    stages = data["parts"]["stages"]["stages"]
    assert "probe (single_pass.probe, uncached)" in stages
    timed = [cost for cost in stages.values() if cost.get("wall") is not None]
    assert len(timed) >= 8 and all(cost["wall"] >= 0 for cost in timed)
    pair = data["parts"]["stages"]["pair"]
    assert _cost_ok(pair["render pair (render.main)"]) and _cost_ok(pair["validate pair (validate.main)"])
    alone, whole = pair["render alone (dense=False)"], pair["whole_over_render_alone"]
    assert _cost_ok(alone)
    expected = (pair["render pair (render.main)"]["cpu"] + pair["validate pair (validate.main)"]["cpu"]) / alone["cpu"]
    assert whole["cpu"] == pytest.approx(expected, rel=2e-3, abs=2e-3) and whole["cpu"] > 1  # dense and checks cost
    assert pair["target"]["on"] == "cpu" and pair["target"]["met"] is (whole["cpu"] <= pair["target"]["target"])
    # POV-Ray's floor: its CPU in the whole pair plus the render alone's Python, at most the whole
    floor, rendered, validated = (
        pair["povray_floor"],
        pair["render pair (render.main)"],
        pair["validate pair (validate.main)"],
    )
    assert floor["povray_cpu"] == pytest.approx(rendered["cpu_children"] + validated["cpu_children"], abs=2e-3)
    assert floor["cpu"] == pytest.approx((floor["povray_cpu"] + alone["cpu_self"]) / alone["cpu"], rel=2e-3, abs=2e-3)
    assert 1 < floor["cpu"] <= whole["cpu"] + 2e-3  # the dense trace's POV-Ray runs cost; never above the whole
    geometry = data["parts"]["project"]
    for part in ("project", "epipolar_curve"):
        assert geometry[part]["loop_over_vectorised_time"] > 0 and geometry[part]["peak_bytes"] > 0
    scan = geometry["dense_scan"]
    assert scan["same_roots"] is True and scan["roots"] > 0 and scan["full_over_coarse_to_fine_cpu"] > 0
    (row,) = geometry["correspondence_vs_render"]
    assert set(row["costs"]) == {"render per camera", "dense trace per camera", "correspondence per direction"}
    assert all(_cost_ok(cost) for cost in row["costs"].values())
    assert set(row["directions"]) == {"cam1 -> cam2", "cam2 -> cam1"}
    assert all(d["points"] > 0 and d["observations"] > 0 for d in row["directions"].values())
    assert row["correspondence_over_render_cpu"] == pytest.approx(
        row["costs"]["correspondence per direction"]["cpu"] / row["costs"]["render per camera"]["cpu"], abs=0.01
    )


def test_stereo_against_sgbm(bench):
    data, _ = bench
    part = data["parts"]["stereo"]
    cases = part["cases"]
    assert set(cases) == {"curve", "curve_passes", "sgbm", "sgbm_hh"} and all(_cost_ok(case) for case in cases.values())
    assert part["ratio"]["curve_passes / sgbm_hh"]["cpu"] == pytest.approx(
        cases["curve_passes"]["cpu"] / cases["sgbm_hh"]["cpu"], rel=2e-3, abs=2e-3
    )
    for name in ("sgbm", "sgbm_hh"):
        assert part["ratio"][f"curve / {name}"]["wall"] == pytest.approx(
            cases["curve"]["wall"] / cases[name]["wall"], rel=2e-3, abs=2e-3
        )
    assert part["target"]["on"] == "cpu" and part["target"]["measured"] == part["ratio"]["curve / sgbm_hh"]["cpu"]
    labels, sgbm = part["labels"], part["sgbm_num_disparities"]
    assert sgbm % 16 == 0 and labels <= sgbm < labels + 16
    assert part["target"]["met"] == (part["target"]["measured"] <= part["target"]["target"])
    assert part["curve_peak_traced_bytes"] > 0 and part["volume_uint16_bytes"] > 0


def test_markdown_has_every_table(bench):
    data, text = bench
    assert text.startswith("# Benchmarks")
    for heading in (
        "## Rendering: fig4a cam1",
        "## Rendering: cost against W",
        "## Rendering: expensive rays",
        "## Stages:",
        "## Geometry:",
        "Dense correspondence (median of both directions",
        "## Stereo:",
    ):
        assert heading in text
    assert data["machine"]["povray_version"] in text
    assert "Quick run" in text


def test_an_out_that_is_a_file_is_refused_before_any_benchmark(tmp_path, capsys):
    from benchmarks.__main__ import main

    out = tmp_path / "afile"
    out.write_text("a file")
    assert main(["--quick", "--out", str(out), "project"]) == 3
    err = capsys.readouterr().err
    assert f"benchmarks: error: {out}: is a file, not a folder; remove it, or choose another --out" in err
    assert "== bench" not in err and out.read_text() == "a file"  # no benchmark ran
