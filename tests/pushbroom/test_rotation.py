import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pushbroom as pb

angle = st.floats(-np.pi, np.pi, allow_nan=False)


def printed_eq17(theta, phi, psi):
    """Eq. 17 multiplied out from the three printed factor matrices (independent of Eqs. 18-20)."""
    c, s = np.cos, np.sin
    rx_t = np.array([[1, 0, 0], [0, c(theta), s(theta)], [0, -s(theta), c(theta)]])
    ry_t = np.array([[c(phi), 0, -s(phi)], [0, 1, 0], [s(phi), 0, c(phi)]])
    rz_t = np.array([[c(psi), s(psi), 0], [-s(psi), c(psi), 0], [0, 0, 1]])
    return rx_t @ ry_t @ rz_t


@settings(max_examples=300, deadline=None)
@given(angle, angle, angle)
def test_rows_are_eq17_product(theta, phi, psi):
    np.testing.assert_allclose(pb.rotation(theta, phi, psi), printed_eq17(theta, phi, psi), atol=1e-15)


@settings(max_examples=300, deadline=None)
@given(angle, angle, angle)
def test_proper_rotation_and_round_trip(theta, phi, psi):
    cam_from_world = pb.rotation(theta, phi, psi)
    np.testing.assert_allclose(cam_from_world @ cam_from_world.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(cam_from_world) == pytest.approx(1.0, abs=1e-14)
    # i x j = k: the rows form a right-handed frame
    np.testing.assert_allclose(np.cross(cam_from_world[0], cam_from_world[1]), cam_from_world[2], atol=1e-14)
    back = pb.angles_from_rotation(cam_from_world)
    np.testing.assert_allclose(pb.rotation(*back), cam_from_world, atol=1e-12)


@pytest.mark.parametrize("phi", [np.pi / 2, -np.pi / 2])
def test_gimbal_lock_keeps_the_rotation(phi):
    cam_from_world = pb.rotation(0.7, phi, -0.4)
    theta, phi_back, psi = pb.angles_from_rotation(cam_from_world)
    assert psi == 0.0 and phi_back == pytest.approx(phi)
    np.testing.assert_allclose(pb.rotation(theta, phi_back, psi), cam_from_world, atol=1e-12)


def test_broadcasts_over_leading_dimensions():
    theta = np.zeros((4, 5))
    assert pb.rotation(theta, 0.1, np.linspace(0, 1, 5)).shape == (4, 5, 3, 3)
    assert pb.angles_from_rotation(pb.rotation(theta, 0.1, 0.2)).shape == (4, 5, 3)


def test_zero_pose_looks_along_plus_z_upright():
    """CONVENTIONS: at zero angles i = +X (right), j = +Y (down), k = +Z (forward)."""
    np.testing.assert_array_equal(pb.rotation(0, 0, 0), np.eye(3))
    # A positive phi turns the optical axis towards +X... as Eq. 20 says: k = (sin phi, 0, cos phi).
    np.testing.assert_allclose(pb.rotation(0, 0.3, 0)[2], [np.sin(0.3), 0, np.cos(0.3)])
