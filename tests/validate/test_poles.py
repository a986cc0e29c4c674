"""Poles drawn in the figure: only where v2 runs to infinity, not at a removable 0/0."""

import numpy as np

import pushbroom as pb
from validate.curves import poles


def rig(phi):
    return pb.PushbroomCamera(
        f=180, height=241, trajectory=pb.ParallelPerspective(width=600, velocity=[0.02, 0, 0], phi=phi)
    )


def test_slits_of_one_rig_have_no_pole_where_camera_2_passes_camera_1():
    """Same line, symmetric slits: z_k2 changes sign where t_k2 = t_k1, but v2 stays finite."""
    cam1, cam2 = rig(0.3), rig(-0.3)
    u1, v1 = 200.25, 80.0
    curve = pb.epipolar_curve(cam1, cam2, [u1], [v1], np.linspace(-0.5, 599.5, 1201))
    depth2 = curve.depth2[0]
    assert np.any(np.sign(depth2[:-1]) * np.sign(depth2[1:]) < 0)  # the sign does change ...
    assert np.all(np.isfinite(curve.v2[0]))
    assert np.max(np.abs(curve.v2[0] - cam2.p_v)) < 10 * cam2.height  # ... and v2 stays bounded
    assert poles(cam1, cam2, u1, v1).size == 0


def test_a_true_pole_is_found():
    """Offset the second rig sideways: the ray now meets view plane 2 where z_k2 -> 0, y_k2 != 0."""
    cam1 = rig(0.3)
    cam2 = pb.PushbroomCamera(
        f=180,
        height=241,
        trajectory=pb.ParallelPerspective(width=600, velocity=[0.02, 0, 0], origin=[0, 0.4, 0], phi=-0.3),
    )
    found = poles(cam1, cam2, 200.25, 80.0)
    assert found.size == 1
    curve = pb.epipolar_curve(cam1, cam2, [200.25], [80.0], found + np.array([-1e-6, 1e-6]))
    assert np.all(np.abs(curve.v2[0] - cam2.p_v) > 1e3)
    assert np.sign(curve.depth2[0, 0]) != np.sign(curve.depth2[0, 1])
