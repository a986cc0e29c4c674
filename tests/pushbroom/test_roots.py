"""``PushbroomCamera.project`` on points that lie exactly in a sampled view plane.

Every pixel's ray of column ``u`` lies in the view plane ``i(u) . (p - t(u)) = 0`` (Eq. 6) of
that column, so a ray-traced point (dense ground truth) sits, to rounding, on the very grid
sample the root search scans: ``|x_k| ~ 1e-17 m``, whose sign depends on how it is rounded.
These tests build such points on random 6 DOF cameras and check that each comes back at its
own ``(u, v)``, once, and that every root returned satisfies Eq. 6.

The property test draws 60 cameras per run; ``PUSHBROOM_ROOT_EXAMPLES=20000`` runs the long
sweep (20 000 cameras passed, none failed, in 284 s on the 2-core machine, after the fix that
keeps an exact grid sample over a bracket's root stopping 1e-9 short of it).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import pushbroom as pb
from pushbroom.tolerances import TOL

#: Pixels: how close a point built on pixel ``(u, v)``'s ray must come back (the issue's bound).
PIXEL_TOL = 1e-6


def random_camera(seed: int, width: int) -> pb.PushbroomCamera:
    """A camera whose six pose parameters all drift and wobble (up to ~5e-3 rad per column)."""
    rng = np.random.default_rng(seed)
    trajectory = pb.General6DOF(
        width=width,
        offset=[*rng.uniform(-0.4, 0.4, 3), *rng.uniform(-1, 1, 3)],
        rate=[*rng.uniform(-2e-3, 2e-3, 3), *rng.uniform(-0.03, 0.03, 3)],
        amplitude=[*rng.uniform(0, 0.15, 3), *rng.uniform(0, 0.2, 3)],
        period=rng.uniform(80, 400, 6),
        phase=rng.uniform(-np.pi, np.pi, 6),
    )
    return pb.PushbroomCamera(
        f=rng.uniform(80, 600), height=int(rng.integers(16, 400)), trajectory=trajectory, p_v=rng.uniform(-5, 400)
    )


def sample_times(camera: pb.PushbroomCamera, samples_per_column: int) -> np.ndarray:
    """The times ``project`` samples Eq. 6 at, computed as it does, inside the panorama."""
    width = camera.width
    grid = np.linspace(-1.0, width, (width + 1) * samples_per_column + 1)
    return grid[(grid >= 0) & (grid <= width - 1)]


def points_on_rays(camera, u, v, depth) -> np.ndarray:
    """``t(u) + z_k (k(u) + (v - p_v) / f j(u))``: the point of pixel ``(u, v)`` at depth ``z_k``, (N, 3)."""
    cam_from_world, centre = camera.frames(u)
    ray = cam_from_world[:, 2] + ((v - camera.p_v) / camera.f)[:, None] * cam_from_world[:, 1]
    return centre + depth[:, None] * ray


def assert_on_view_planes(camera, points, obs) -> None:
    """Every returned root satisfies Eq. 6: ``|x_k| / |p_k| <= TOL.view_plane_residual``."""
    p_k = camera.cam_from_world_points(obs.u, points[obs.point])
    relative = np.abs(p_k[:, 0]) / np.linalg.norm(p_k, axis=1)
    worst = relative.max(initial=0.0)
    assert worst <= TOL.view_plane_residual, f"a returned root is {worst:.3g} rad off its view plane"


def assert_back_at_own_pixel(camera, points, u, v, depth, samples_per_column) -> None:
    obs = camera.project(points, samples_per_column=samples_per_column)
    assert_on_view_planes(camera, points, obs)
    for n in range(len(points)):
        mine = (obs.point == n) & (np.abs(obs.u - u[n]) <= TOL.root_u)
        assert np.count_nonzero(mine) == 1, (
            f"point {n} on the ray of (u, v) = ({u[n]!r}, {v[n]:.6f}) came back at "
            f"u = {obs.u[obs.point == n].tolist()}, v = {obs.v[obs.point == n].tolist()}"
        )
        assert abs(obs.v[mine][0] - v[n]) <= PIXEL_TOL
        assert obs.depth[mine][0] == pytest.approx(depth[n], rel=1e-9)


def test_the_issue_reproduction_comes_back_at_its_pixel():
    """The point of fig4a camera 1's pixel (383, 100) came back at u = 384, v = 99.83."""
    import scenes

    cam = scenes.load_scenario(Path(__file__).parents[2] / "scenes" / "scenarios" / "fig4a.toml").cameras[0]
    u, v, depth = np.array([383.0]), np.array([100.0]), np.array([1.5])
    assert_back_at_own_pixel(cam, points_on_rays(cam, u, v, depth), u, v, depth, 1)


@pytest.mark.parametrize("samples_per_column", [1, 2, 3, 8])
def test_every_column_of_a_camera(samples_per_column):
    """Three rows x three depths on the ray of every sample of a 6 DOF camera: all come back."""
    cam = random_camera(7, width=120)
    times = sample_times(cam, samples_per_column)
    u = np.repeat(times, 9)
    v = np.tile(np.repeat([1.0, cam.height / 2, cam.height - 2.0], 3), len(times))
    depth = np.tile([0.3, 2.5, 40.0], 3 * len(times))
    assert_back_at_own_pixel(cam, points_on_rays(cam, u, v, depth), u, v, depth, samples_per_column)


#: Examples of the property test below; ``PUSHBROOM_ROOT_EXAMPLES=20000`` runs the long sweep.
ROOT_EXAMPLES = int(os.environ.get("PUSHBROOM_ROOT_EXAMPLES", "60"))


@settings(max_examples=ROOT_EXAMPLES, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), samples_per_column=st.sampled_from([1, 2, 4, 5, 8]), width=st.integers(20, 300))
# One sample per column, two roots 0.17 column apart, one exactly at sample 112: the bracket
# ending there stopped 1.1e-9 short of it and was kept instead of the exact sample.
@example(seed=4870, samples_per_column=1, width=181)
def test_points_on_sampled_view_planes_project_to_their_pixel(seed, samples_per_column, width):
    cam = random_camera(seed, width=width)
    times = sample_times(cam, samples_per_column)
    rng = np.random.default_rng(seed)
    u = rng.choice(times, 40)
    v = rng.uniform(-0.5, cam.height - 0.5, 40)
    depth = np.exp(rng.uniform(np.log(0.05), np.log(200.0), 40))
    assert_back_at_own_pixel(cam, points_on_rays(cam, u, v, depth), u, v, depth, samples_per_column)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), samples_per_column=st.sampled_from([1, 3, 8]))
def test_every_root_returned_satisfies_eq6(seed, samples_per_column):
    """Random points anywhere (not built on rays): each root is on its view plane."""
    cam = random_camera(seed, width=200)
    points = np.random.default_rng(seed).uniform([-20, -10, -20], [20, 10, 20], (300, 3))
    assert_on_view_planes(cam, points, cam.project(points, samples_per_column=samples_per_column))


def test_a_point_never_in_a_view_plane_has_no_observation():
    """Far beside a linear camera's path, never crossed: no roots, empty arrays of every field."""
    cam = pb.PushbroomCamera(f=100.0, height=51, trajectory=pb.LinearPushbroom(width=60, velocity=[0.1, 0, 0]))
    obs = cam.project([[500.0, 0.2, 5.0], [-500.0, 0.0, 1.0]])
    assert len(obs.u) == len(obs.point) == len(obs.v) == 0


def test_a_root_exactly_at_a_sample_is_returned_once():
    """A point whose view-plane distance is exactly 0.0 at a grid sample: one observation there.

    A linear camera along +X at speed 0.1 m/column with i = +X: the point x = 3.0 m has
    ``i . (p - t(30)) = 3.0 - 30 * 0.1 = 0.0`` exactly, and the sign changes through it.
    """
    cam = pb.PushbroomCamera(f=100.0, height=51, trajectory=pb.LinearPushbroom(width=60, velocity=[0.1, 0, 0]))
    for samples_per_column in (1, 2, 4):
        obs = cam.project([[3.0, 0.2, 5.0]], samples_per_column=samples_per_column)
        assert obs.u.tolist() == [pytest.approx(30.0, abs=TOL.root_u)]


def test_a_tangent_root_at_a_sample_is_returned_once():
    """The view plane only touches the point at a sample (no sign change): one observation, not two.

    A camera turning about its vertical axis with phi(u) = a (u - 10)^2 sees the point on its
    initial view plane direction only at u = 10, where x_k touches zero from one side.
    """
    poses = np.zeros((21, 6))
    u = np.arange(21.0)
    poses[:, 1] = 1e-3 * (u - 10) ** 2  # phi, radians
    cam = pb.PushbroomCamera.from_poses(poses, f=100.0, height=51)
    _, centre = cam.frames(np.array([10.0]))
    point = centre[0] + np.array([0.0, 0.1, 5.0])  # on the ray of column 10, x_k = 0 exactly
    obs = cam.project(point[None])
    near = np.abs(obs.u - 10.0) <= 1e-6
    assert np.count_nonzero(near) == 1, obs.u.tolist()


def _both_scans(cam, points, samples_per_column, monkeypatch):
    """``project`` with its coarse-to-fine scan, and with the full reference scan of every sample."""
    from pushbroom import camera as module

    fast = cam.project(points, samples_per_column=samples_per_column)
    with monkeypatch.context() as patch:
        patch.setattr(module, "_scan_coarse_to_fine", module._scan_full)
        full = cam.project(points, samples_per_column=samples_per_column)
    return full, fast


def _assert_same_roots(full, fast) -> None:
    """Every root of the full scan, and no other, to ``TOL.root_u``; their ``v`` and depth to rounding.

    (A point on a sampled ray has ``|g| ~ 1e-17`` there; BLAS may round its dot product
    differently in a matrix of another shape, so the bracket may sit on the other side of
    that sample: the root is the same sample.)
    """
    np.testing.assert_array_equal(fast.point, full.point)
    np.testing.assert_allclose(fast.u, full.u, rtol=0, atol=TOL.root_u)
    np.testing.assert_allclose(fast.v, full.v, rtol=0, atol=PIXEL_TOL)
    np.testing.assert_allclose(fast.depth, full.depth, rtol=1e-9)
    np.testing.assert_array_equal(fast.visible, full.visible)


@settings(max_examples=ROOT_EXAMPLES, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), samples_per_column=st.sampled_from([1, 2, 4, 8]), width=st.integers(3, 400))
@example(seed=15027192, samples_per_column=4, width=271)  # a second root hidden beside a root at a sample
@example(seed=347, samples_per_column=4, width=347)  # ... and one in the scan's own bracket from that sample
def test_the_coarse_scan_finds_every_root_of_the_full_scan(seed, samples_per_column, width):
    """Points anywhere and points on sampled rays: the skipped intervals held no root."""
    cam = random_camera(seed, width=width)
    rng = np.random.default_rng(seed)
    anywhere = rng.uniform([-20, -10, -20], [20, 10, 20], (200, 3))
    u = rng.choice(sample_times(cam, samples_per_column), 100)
    on_rays = points_on_rays(cam, u, rng.uniform(0, cam.height, 100), np.exp(rng.uniform(-3, 5, 100)))
    with pytest.MonkeyPatch.context() as monkeypatch:
        _assert_same_roots(*_both_scans(cam, np.concatenate([anywhere, on_rays]), samples_per_column, monkeypatch))


def test_the_coarse_scan_on_a_fast_turning_camera(monkeypatch):
    """A concentric-mosaic-like camera turning a full circle in 60 columns: every root kept."""
    turning = pb.ConcentricMosaic(width=60, radius=1.0, tau=0.2, xi_rate=2 * np.pi / 60)
    cam = pb.PushbroomCamera(f=200.0, height=64, trajectory=turning)
    points = np.random.default_rng(3).uniform([-6, -2, -6], [6, 2, 6], (500, 3))
    full, fast = _both_scans(cam, points, 1, monkeypatch)
    assert len(full.u) > 500  # a full turn sees most points twice
    _assert_same_roots(full, fast)


@settings(max_examples=ROOT_EXAMPLES, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    samples_per_column=st.sampled_from([1, 2, 4, 8]),
    width=st.integers(3, 400),
    reach=st.sampled_from([0.5, 2.0, 7.0]),
)
def test_project_near_finds_every_root_of_project_within_its_reach(seed, samples_per_column, width, reach):
    """``project_near`` (guesses anywhere, off the panorama, NaN): for points anywhere, exactly the
    roots of ``project`` with ``|u - near_u| <= reach``, to ``TOL.root_u`` (it may add farther
    ones; a root within ``TOL.root_u`` of the reach's edge may be found or not, since each search
    places it to ``TOL.root_u`` only: about 1e-7 of a run's draws, the flake hunt of 2026-12-21);
    for points on a sampled ray, guessed within a column, their own root once. (Such a
    point's ``|g| ~ 1e-17`` at its sample is rounded by another dot product than ``project``'s
    BLAS, so a second root closer than a sample, which ``project`` may miss, may be found.)"""
    cam = random_camera(seed, width=width)
    rng = np.random.default_rng(seed)
    anywhere = rng.uniform([-20, -10, -20], [20, 10, 20], (150, 3))
    near = rng.uniform(-5, width + 5, 150)
    near[::37] = np.nan  # no guess: no root
    near[1] = 1e300  # far off the panorama: none
    full = cam.project(anywhere, samples_per_column=samples_per_column)
    found = cam.project_near(anywhere, near, reach=reach, samples_per_column=samples_per_column)
    assert_on_view_planes(cam, anywhere, found)
    for n in range(len(anywhere)):
        # a root within TOL.root_u of the reach's edge may fall either side of it in either
        # search (each is exact to TOL.root_u only): it may be found or not, nothing else may
        mine = full.u[full.point == n]
        want = np.sort(mine[np.abs(mine - near[n]) <= reach - TOL.root_u])
        edge = mine[np.abs(np.abs(mine - near[n]) - reach) < TOL.root_u]
        got = np.sort(found.u[found.point == n])
        got = got[np.abs(got - near[n]) <= reach + TOL.root_u]
        inside = got[np.abs(got - near[n]) <= reach - 2 * TOL.root_u]
        assert len(want) <= len(got) <= len(want) + len(edge), (n, near[n], want.tolist(), got.tolist())
        for root in want:  # every root well inside the reach is found
            assert np.min(np.abs(got - root)) <= TOL.root_u, (n, near[n], root, got.tolist())
        for root in got:  # and nothing that is not a root of project
            assert np.min(np.abs(np.concatenate([want, edge]) - root)) <= TOL.root_u, (n, root, want.tolist())
        assert len(inside) <= len(want)
    assert not np.isin(found.point, np.flatnonzero(~np.isfinite(near) | (near > 1e6))).any()

    u = rng.choice(sample_times(cam, samples_per_column), 100)
    v, depth = rng.uniform(0, cam.height, 100), np.exp(rng.uniform(-3, 5, 100))
    on_rays = points_on_rays(cam, u, v, depth)
    obs = cam.project_near(
        on_rays, u + rng.uniform(-1, 1, 100), reach=max(reach, 1.0), samples_per_column=samples_per_column
    )
    assert_on_view_planes(cam, on_rays, obs)
    for n in range(len(on_rays)):
        mine = (obs.point == n) & (np.abs(obs.u - u[n]) <= TOL.root_u)
        assert np.count_nonzero(mine) == 1, (n, u[n], obs.u[obs.point == n].tolist())
        assert abs(obs.v[mine][0] - v[n]) <= PIXEL_TOL


def _assert_the_second_root_is_found(monkeypatch, seed: int, width: int, ray: int, sample: float) -> None:
    """In the comparison test's batch of ``seed`` (4 samples a column; the rounding depends on the
    batch), the point on the ray of ``sample`` (``on_rays[ray]``) crosses the view plane once more
    before the next sample, by the sign of ``x_k`` on 2000 points between them (independent of
    ``project``); both scans find that root and the one at the sample."""
    cam = random_camera(seed, width=width)
    rng = np.random.default_rng(seed)
    anywhere = rng.uniform([-20, -10, -20], [20, 10, 20], (200, 3))
    u = rng.choice(sample_times(cam, 4), 100)
    on_rays = points_on_rays(cam, u, rng.uniform(0, cam.height, 100), np.exp(rng.uniform(-3, 5, 100)))
    batch, point, index = np.concatenate([anywhere, on_rays]), on_rays[ray], len(anywhere) + ray
    assert u[ray] == sample
    between = np.linspace(sample, sample + 0.25, 2001)[1:-1]
    x_k = cam.cam_from_world_points(between, np.repeat(point[None], len(between), axis=0))[:, 0]
    crossings = between[:-1][np.sign(x_k[:-1]) != np.sign(x_k[1:])]
    assert len(crossings) == 1  # one more root strictly between the two samples
    full, fast = _both_scans(cam, batch, 4, monkeypatch)
    for scan, obs in (("coarse", fast), ("full", full)):
        near = obs.u[(obs.point == index) & (obs.u > sample - 0.25) & (obs.u < sample + 0.25)]
        assert len(near) == 2, (scan, obs.u[obs.point == index].tolist())
        assert near[0] == pytest.approx(sample, abs=TOL.root_u)
        assert abs(near[1] - crossings[0]) <= 0.25 / 2000 + TOL.root_u


def test_a_second_root_beside_a_root_at_a_sample_is_found(monkeypatch):
    """A point on the ray of sample u = 40.75 that crosses the view plane again at u = 40.9707,
    before the next sample (the flake hunt of 2026-12-21: seed 15027192, 4 samples a column,
    width 271, the point 134 m deep, point 222 of that batch). ``g`` at its own sample is rounding
    noise (~1e-15); where it rounded to the next sample's sign, a scan missed the second root
    (``PushbroomCamera._beside_touches``): the full scan did, in this batch (projected alone, the
    point rounds the other way)."""
    _assert_the_second_root_is_found(monkeypatch, 15027192, 271, 22, 40.75)


def test_a_second_root_inside_the_scans_bracket_from_a_root_at_a_sample_is_found(monkeypatch):
    """A point on the ray of sample u = 229 whose ``g`` rises to 2.5e-6 m and falls back through zero at
    u = 229.045, before the next sample (a seed sweep of 2026-12-21, eleventh session: seed 347, 4
    samples a column, width 347, point 212). Where ``g(229)``'s rounding noise came out positive, the
    scan bracketed [229, 229.25] itself, and the refinement settled on the bracket's end (the touch)
    and lost the second root (``PushbroomCamera._beside_touches`` now replaces such a bracket): the
    full scan did."""
    _assert_the_second_root_is_found(monkeypatch, 347, 347, 12, 229.0)


@settings(max_examples=ROOT_EXAMPLES, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), samples_per_column=st.sampled_from([1, 2, 4, 8]), width=st.integers(3, 400))
@example(seed=9974791, samples_per_column=1, width=329)  # a flat root: the two differ by 1.03e-9 columns
def test_the_secant_refinement_finds_the_roots_of_illinois(seed, samples_per_column, width):
    """``_refine_roots`` (secant steps, a confirmed bracket) against ``_refine_illinois`` alone (the
    solver before it, kept for the brackets it does not confirm): the same observations, their
    roots to ``TOL.root_u``, for points anywhere and points on sampled rays (roots at a bracket's
    end), with brackets confirmed (those left to Illinois: two roots in one bracket, one of them
    at its end; an exact zero).

    Where ``g`` is flat at a root, its rounding noise (``_rounding_bounds``) leaves the sign of
    ``g`` undecided over ``noise / |g'|`` columns either side, and any solver's root lies in that
    band: there the two agree to ``TOL.root_u + 2 noise / |g'|`` (seed 9974791: a point 28 m
    deep on a view plane turning 1.8e-6 m a column, sign noise over ~4e-8 columns; the two
    roots 1.2e-9 and 1.3e-10 columns from a bisection to the last bit). Elsewhere the band is
    ~1e-11 column and the bound is ``TOL.root_u`` as before."""
    cam = random_camera(seed, width=width)
    rng = np.random.default_rng(seed)
    anywhere = rng.uniform([-20, -10, -20], [20, 10, 20], (200, 3))
    u = rng.choice(sample_times(cam, samples_per_column), 100)
    points = np.concatenate(
        [anywhere, points_on_rays(cam, u, rng.uniform(0, cam.height, 100), np.exp(rng.uniform(-3, 5, 100)))]
    )
    module = pb.camera
    illinois = module.PushbroomCamera._refine_illinois
    refine = module.PushbroomCamera._refine_roots
    brackets, left = [], []
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(
            module.PushbroomCamera, "_refine_roots", lambda self, p, *a: brackets.append(len(p)) or refine(self, p, *a)
        )
        patch.setattr(
            module.PushbroomCamera, "_refine_illinois", lambda self, p, *a: left.append(len(p)) or illinois(self, p, *a)
        )
        fast = cam.project(points, samples_per_column=samples_per_column)
    assert sum(left) < max(sum(brackets), 1)  # the secant path was taken
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(
            module.PushbroomCamera,
            "_refine_roots",
            lambda self, p, lo, hi, g_lo, g_hi, noise: illinois(
                self, p, *(np.array(a, dtype=float) for a in (lo, hi, g_lo, g_hi)), np.asarray(g_lo) <= 0
            ),
        )
        old = cam.project(points, samples_per_column=samples_per_column)
    np.testing.assert_array_equal(fast.point, old.point)
    noise = pb.camera._rounding_bounds(points[old.point], cam._scan_grid(samples_per_column)[3])
    step = 1e-3  # columns: |g'| at the root, from g beyond its noise
    at = points[old.point]
    slope = np.abs(cam.view_plane_distance(old.u + step, at) - cam.view_plane_distance(old.u - step, at)) / (2 * step)
    with np.errstate(divide="ignore"):
        band = TOL.root_u + 2 * noise / slope
    assert np.all(np.abs(fast.u - old.u) <= band), np.max(np.abs(fast.u - old.u) - band)
    # v to a pixel tolerance, or relatively where it is huge (a point nearly in the camera's centre plane)
    np.testing.assert_allclose(fast.v, old.v, rtol=1e-9, atol=PIXEL_TOL)
    np.testing.assert_allclose(fast.depth, old.depth, rtol=1e-9)
    np.testing.assert_array_equal(fast.visible, old.visible)
    assert_on_view_planes(cam, points, fast)


@pytest.mark.parametrize("seed", [3, 17, 271])
def test_the_beside_touch_distances_are_view_plane_distance_bit_for_bit(seed):
    """``_beside_touches``' shortcuts give :meth:`view_plane_distance`'s and ``frames``' numbers, the same bits.

    ``_plane_distance_and_centre`` (one evaluation of the poses for ``g`` and the centres) and
    ``_plane_distance_at_samples`` (the grid's poses gathered), on a General6DOF camera and on a
    camera of sampled poses (whose ``frames`` is the base class's too).
    """
    rng = np.random.default_rng(seed)
    camera = random_camera(seed, 240)
    sampled = pb.PushbroomCamera.from_poses(camera.trajectory.poses(np.arange(240.0)), f=camera.f, height=camera.height)
    points = rng.uniform(-6, 6, (5000, 3))
    for cam in (camera, sampled):
        grid = np.linspace(-1.0, cam.width, (cam.width + 1) * 4 + 1)
        at = rng.integers(0, len(grid), len(points))
        u = grid[at] + 1e-3 * rng.choice([-0.25, 0.25], len(points))
        distance, centre = cam._plane_distance_and_centre(u, points)
        assert distance.tobytes() == cam.view_plane_distance(u, points).tobytes()
        assert np.ascontiguousarray(centre).tobytes() == np.ascontiguousarray(cam.frames(u)[1]).tobytes()
        at_samples = cam._plane_distance_at_samples(grid, at, points)
        assert at_samples.tobytes() == cam.view_plane_distance(grid[at], points).tobytes()
