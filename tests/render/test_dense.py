"""Dense ground truth (``render.dense``) on scenes whose answer is known in closed form.

Real POV-Ray: each test traces a small camera (tens of columns) against a scene written here
with the object table of ``scenes.text`` (``Pushbroom_objects``, ``Pushbroom_object_ids``,
``Pushbroom_scene``), and compares every pixel with the closed form.
"""

from __future__ import annotations

import numpy as np
import pytest

from pushbroom import PushbroomCamera
from pushbroom.trajectory import LinearPushbroom
from render import dense, dense_trace
from scenes import SceneObject

pytestmark = pytest.mark.povray

RADIUS = 20.0  # metres: the sphere around the cameras
FLOOR_Y = 1.5  # metres: the plane y = 1.5 (+Y is down), below the cameras


def _table(objects) -> str:
    names = ", ".join(o.identifier for o in objects)
    ids = ", ".join(str(o.id) for o in objects)
    members = " ".join(f"object {{ {o.identifier} }}" for o in objects)
    return (
        f"#declare Pushbroom_object_count = {len(objects)};\n"
        f"#declare Pushbroom_objects = array[{len(objects)}] {{ {names} }}\n"
        f"#declare Pushbroom_object_ids = array[{len(objects)}] {{ {ids} }}\n"
        f"#declare Pushbroom_scene = union {{ {members} }}\n"
    )


def _scene(declarations: dict) -> tuple[str, tuple]:
    objects = tuple(SceneObject(name, -(n + 1), name) for n, name in enumerate(declarations))
    text = "".join(f"#declare {name} = {body}\nobject {{ {name} }}\n" for name, body in declarations.items())
    return text + _table(objects), objects


def _camera(width=24, height=20, f=12.0, velocity=(0.05, 0.0, 0.02), origin=(0.3, -0.2, 0.1), phi=0.2, theta=0.1):
    return PushbroomCamera(
        f=f,
        height=height,
        trajectory=LinearPushbroom(
            width=width, velocity=np.array(velocity), origin=np.array(origin), phi=phi, theta=theta
        ),
    )


def test_depth_and_point_in_a_sphere_above_a_plane_are_exact(tmp_path, povray_executable):
    """Inside a sphere of radius R cut by the plane y = FLOOR_Y: every pixel to 1e-9 relative."""
    text, objects = _scene(
        {
            "Test_sphere": f"sphere {{ <0, 0, 0>, {RADIUS!r} pigment {{ rgb 0.5 }} }}",
            "Test_floor": f"plane {{ y, {FLOOR_Y!r} pigment {{ rgb 0.3 }} }}",
        }
    )
    camera = _camera()
    truth = dense_trace.trace_camera(text, objects, camera, tmp_path, executable=povray_executable, band=10)
    origin, direction = dense_trace.pixel_rays(camera)
    # closed form: the ray o + lambda d meets |x| = R at the positive root, the plane y = FLOOR_Y at
    # (FLOOR_Y - o_y) / d_y when d_y > 0; the first of the two is hit
    b = np.sum(origin * direction, axis=-1)
    a = np.sum(direction * direction, axis=-1)
    c = np.sum(origin * origin, axis=-1) - RADIUS**2
    to_sphere = (-b + np.sqrt(b * b - a * c)) / a
    with np.errstate(divide="ignore"):
        to_plane = np.where(direction[..., 1] > 0, (FLOOR_Y - origin[..., 1]) / direction[..., 1], np.inf)
    on_plane = to_plane < to_sphere
    lam = np.minimum(to_sphere, to_plane)
    expected_point = origin + lam[..., None] * direction
    assert truth.hit.all()
    assert 0.2 < on_plane.mean() < 0.8  # both surfaces in view
    np.testing.assert_allclose(truth.point, expected_point, rtol=1e-9, atol=0)
    np.testing.assert_allclose(truth.z_k, lam * camera.f, rtol=1e-9)  # k . d = f
    np.testing.assert_allclose(truth.ray_range, lam * np.sqrt(a), rtol=1e-9)
    assert np.all(truth.ray_range >= truth.z_k)
    np.testing.assert_array_equal(truth.object_id, np.where(on_plane, -2, -1))
    sphere_normal = -expected_point / RADIUS  # seen from inside: POV-Ray turns it toward the ray? check both
    normal = truth.normal
    plane_normal = np.broadcast_to([0.0, 1.0, 0.0], normal.shape)
    np.testing.assert_allclose(
        np.abs(np.sum(normal * np.where(on_plane[..., None], plane_normal, sphere_normal), -1)), 1.0, atol=1e-9
    )
    # the files round trip: float64 .npz exactly, the EXR by name
    dense.save(tmp_path / "cam1.dense.npz", truth)
    loaded = dense.load(tmp_path / "cam1.dense.npz")
    np.testing.assert_array_equal(loaded.point, truth.point)
    assert loaded.camera == truth.camera
    dense.write_exr(tmp_path / "cam1.dense.exr", truth)
    import OpenImageIO as oiio

    image = oiio.ImageInput.open(str(tmp_path / "cam1.dense.exr"))
    names = image.spec().channelnames
    pixels = image.read_image(format=oiio.FLOAT)
    image.close()
    assert set(names) == set(dense.EXR_CHANNELS)
    np.testing.assert_allclose(pixels[..., names.index("Z")], truth.z_k, rtol=1e-6)
    np.testing.assert_array_equal(pixels[..., names.index("object_id")], truth.object_id)


def test_a_ray_that_hits_nothing_is_masked(tmp_path, povray_executable):
    text, objects = _scene({"Test_floor": f"plane {{ y, {FLOOR_Y!r} pigment {{ rgb 0.3 }} }}"})
    camera = _camera(phi=0.0, theta=0.0)
    truth = dense_trace.trace_camera(text, objects, camera, tmp_path, executable=povray_executable)
    origin, direction = dense_trace.pixel_rays(camera)
    expected = direction[..., 1] > 0  # only rays going down meet the floor
    np.testing.assert_array_equal(truth.hit, expected)
    assert np.isnan(truth.point[~expected]).all() and np.isnan(truth.z_k[~expected]).all()
    assert (truth.object_id[~expected] == 0).all() and (truth.object_id[expected] == -1).all()


def test_a_scene_without_the_object_table_is_refused(tmp_path, povray_executable):
    with pytest.raises(dense.DenseError, match="Pushbroom_scene"):
        dense_trace.trace_camera("sphere { 0, 1 }\n", (), _camera(), tmp_path, executable=povray_executable)


WALL_Z = 8.0
BLOCK = ((-0.6, -0.8, 3.8), (0.6, 0.8, 4.4))  # the occluder, min and max corner (metres)


def _segment_hits_box(start, end, lo, hi):
    """Whether the segments ``start -> end`` ``(N, 3)`` pass through the box (slab test), and how far inside."""
    d = end - start
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (np.asarray(lo) - start) / d
        t1 = (np.asarray(hi) - start) / d
    near = np.nanmax(np.minimum(t0, t1), axis=1)
    far = np.nanmin(np.maximum(t0, t1), axis=1)
    return (near < far) & (far > 0) & (near < 1), far - near


def test_occlusion_status_is_right_on_both_sides_of_an_occluder(tmp_path, povray_executable):
    """Two cameras slide past a block in front of a wall: each wall point's status against the slab test."""
    lo, hi = BLOCK
    text, objects = _scene(
        {
            "Test_wall": f"box {{ <-30, -30, {WALL_Z!r}>, <30, 30, {WALL_Z + 1!r}> pigment {{ rgb 0.5 }} }}",
            "Test_block": f"box {{ <{lo[0]}, {lo[1]}, {lo[2]}>, <{hi[0]}, {hi[1]}, {hi[2]}> pigment {{ rgb 0.2 }} }}",
        }
    )
    # the view planes turn +-0.1 rad about +Y: each wall point is seen from two directions
    cameras = [
        _camera(width=60, height=24, f=20.0, velocity=(0.08, 0, 0), origin=(-2.4, 0.0, dz), phi=phi, theta=0.0)
        for dz, phi in ((0.0, 0.1), (-0.5, -0.1))
    ]
    truths = [
        dense_trace.trace_camera(
            text, objects, cam, tmp_path / f"c{n}", executable=povray_executable, camera_name=f"cam{n + 1}"
        )
        for n, cam in enumerate(cameras)
    ]
    runner = dense_trace.Runner(text, tmp_path / "occlusion", povray_executable, 2)
    for a, b in ((0, 1), (1, 0)):
        corr = dense_trace.correspond(truths[a], cameras[b], runner, f"cam{b + 1}")
        rows, cols = np.nonzero((truths[a].object_id != 0) & (corr.count == 1))
        status = corr.status[rows, cols]
        in_view = np.isin(status, (dense.VISIBLE, dense.OCCLUDED))
        rows, cols, status = rows[in_view], cols[in_view], status[in_view]
        _, centre = cameras[b].frames(corr.u[rows, cols])
        point = truths[a].point[rows, cols]
        end = point - 1e-6 * (point - centre) / np.linalg.norm(point - centre, axis=1, keepdims=True)
        blocked, depth = _segment_hits_box(centre, end, lo, hi)  # stops short of the point's own surface
        clear = np.abs(depth) > 1e-5  # not grazing an edge or face of the block
        assert clear.mean() > 0.9
        np.testing.assert_array_equal(status[clear] == dense.OCCLUDED, blocked[clear])
        # the wall: both statuses occur, visible on both sides of the block's shadow
        wall = truths[a].object_id[rows, cols] == -1
        occluded_cols = cols[wall & (status == dense.OCCLUDED)]
        visible_cols = cols[wall & (status == dense.VISIBLE)]
        assert len(occluded_cols) > 20 and len(visible_cols) > 100
        assert (visible_cols < occluded_cols.min()).any() and (visible_cols > occluded_cols.max()).any()
        # the block: the faces the other camera sees are visible, the ones turned away occluded (by itself)
        block = truths[a].object_id[rows, cols] == -2
        assert (status[block] == dense.VISIBLE).any()


@pytest.mark.parametrize(("interrupt", "status"), [(KeyboardInterrupt, 130), ("terminated", 143)])
def test_an_interrupted_dense_parse_says_which_signal_stopped_it(tmp_path, interrupt, status):
    """Ctrl-C or SIGTERM while the dense parses run: one Interrupted, whose status is 128 + that signal."""
    import signal

    from core import cli

    def stopped(task):
        raise cli.Terminated(signal.SIGTERM) if interrupt == "terminated" else KeyboardInterrupt()

    runner = dense_trace.Runner("// no scene\n", tmp_path / "work", "povray-not-run", 1)
    with pytest.raises(cli.Interrupted, match="dense ground truth: interrupted") as info:
        runner.map([1], stopped)
    assert 128 + int(cli.signal_of(info.value)) == status
