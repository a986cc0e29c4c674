"""core.colour.linear_from_srgb16: the table of the 16-bit codes gives linear_from_srgb's numbers bit for bit."""

import numpy as np

from core.colour import linear_from_srgb, linear_from_srgb16


def test_every_code_is_the_expression_bit_for_bit():
    codes = np.arange(65536, dtype=np.uint16)
    assert linear_from_srgb16(codes).tobytes() == linear_from_srgb(codes / 65535.0).tobytes()


def test_images_of_any_layout_are_the_expression_bit_for_bit():
    rng = np.random.default_rng(5)
    whole = rng.integers(0, 65536, size=(61, 47, 3), dtype=np.uint16)
    for pixels in (
        whole,
        whole[1:, 3:],
        whole[::2, ::3],
        whole.transpose(1, 0, 2),
        rng.permutation(65536).astype(np.uint16),
    ):
        expected = linear_from_srgb(pixels / 65535.0)
        got = linear_from_srgb16(pixels)
        assert got.shape == expected.shape and got.dtype == np.float64
        assert got.tobytes() == expected.tobytes()


def test_another_dtype_is_computed_by_the_expression():
    pixels = np.array([[0, 1000, 65535]], dtype=np.int64)
    assert linear_from_srgb16(pixels).tobytes() == linear_from_srgb(pixels / 65535.0).tobytes()


def test_the_table_cannot_be_changed_through_a_result():
    result = linear_from_srgb16(np.array([7], dtype=np.uint16))
    result[0] = 5.0
    assert linear_from_srgb16(np.array([7], dtype=np.uint16))[0] == linear_from_srgb(7 / 65535.0)
