"""What the cut-off tests share: the synthetic pair with sphere markers, and its camera-2 detection moved.

A detection cut by the image edge is judged against its marker's footprint
(``validate.checks.marker_footprint_px``): tests/validate/test_detection_cut_off.py (the
detection check) and tests/validate/test_structure_cut_off.py (the structure and epipolar checks).
"""

import dataclasses

from validate.checks import check_pair, marker_footprint_px


def with_sphere_markers(pair, radius: float = 0.04):
    """``pair`` with its markers given spheres of ``radius`` m (the synthetic pair draws its discs in
    pixels, radius 0 m: no footprint), so that a cut can move a centroid several pixels."""
    features = tuple(dataclasses.replace(f, marker=dataclasses.replace(f.marker, radius=radius)) for f in pair.features)
    return dataclasses.replace(pair, features=features)


def check_moved(pair, fid, du, dv=0.0, touches_border=True) -> dict:
    """``check_pair`` of ``pair`` with feature ``fid``'s camera-2 detection moved by ``(du, dv)`` px and flagged."""
    moved = [
        dataclasses.replace(d, u=d.u + du, v=d.v + dv, touches_border=touches_border) if d.feature_id == fid else d
        for d in pair.detections[1]
    ]
    return check_pair(dataclasses.replace(pair, detections=(pair.detections[0], moved)))


def feature_record(result: dict, fid) -> dict:
    """Feature ``fid``'s record of a ``check_pair`` result."""
    return next(f for f in result["features"] if f["id"] == fid)


def footprint_in_camera_2(pair, fid) -> float:
    """Feature ``fid``'s marker footprint at its first observation in camera 2, px."""
    feature = next(f for f in pair.features if f.id == fid)
    return marker_footprint_px(pair.cameras[1], feature, pair.truth[1][fid][0])
