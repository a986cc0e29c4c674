"""The matchers the evaluation knows by name, and how a user's is named: ``module:function``.

A matcher is any callable ``matcher(pair: StereoPair) -> Estimate | (u2, v2) | (u2, v2,
valid)``, every array ``(H1, W)`` per pixel of camera 1 (``u2`` column = time and ``v2`` row
in camera 2, pixels; ``valid`` bool, default: where both are finite). One that also takes a
keyword ``depth_range`` (``(z_min, z_max)``, metres) is given the user's depth range when
there is one. :func:`run` calls it and checks its answer (:meth:`Estimate.from_result`), so
a wrong shape or a NaN on a valid pixel is reported with the matcher's name.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable

from .estimate import Estimate
from .pair import StereoError, StereoPair

#: The built-in matchers, by name: ``module:function``.
MATCHERS: dict[str, str] = {
    "curve": "stereo.matcher:match",
    "sgbm": "stereo.baselines:sgbm_rectified",
    "dis": "stereo.baselines:dis_flow",
    "affine": "stereo.baselines:affine_tiles",
}
#: What each built-in is, for the reports.
DESCRIPTIONS = {
    "curve": (
        "the curve matcher: windowed ZNCC along the exact epipolar curves, SGM, slanted windows, "
        "left-right check, the carried-back check (not where camera 2 sees a nearer surface)"
    ),
    "sgbm": "OpenCV StereoSGBM on the panoramas as if rectified (horizontal disparity only)",
    "dis": "OpenCV DIS optical flow (medium preset): unconstrained 2D correspondence",
    "affine": "S2P-style: per tile, affine cameras fitted over the depth range, affine rectification, StereoSGBM",
}


def resolve(name: str) -> tuple[str, Callable]:
    """``(name, callable)`` of a registered name (:data:`MATCHERS`) or a ``module:function``.

    Raises
    ------
    StereoError
        naming the matcher: not registered and not ``module:function``, a module that cannot
        be imported, no such function, not callable.
    """
    target = MATCHERS.get(name, name)
    who = f"matcher {name!r}"
    module_name, sep, function_name = target.partition(":")
    if not sep or not module_name or not function_name:
        raise StereoError(
            f"{who}: <name>: expected one of {', '.join(MATCHERS)} or module:function (e.g. mypackage.mymodule:match)"
        )
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise StereoError(f"{who}: <module>: cannot import {module_name!r} ({error})") from None
    function = module
    for part in function_name.split("."):
        function = getattr(function, part, None)
        if function is None:
            raise StereoError(f"{who}: <function>: module {module_name!r} has no {function_name!r}")
    if not callable(function):
        raise StereoError(f"{who}: <function>: {target} is not callable")
    return name, function


def takes_depth_range(function: Callable) -> bool:
    """Whether ``function`` accepts a keyword ``depth_range``."""
    try:
        parameters = inspect.signature(function).parameters
    except (TypeError, ValueError):
        return False
    return "depth_range" in parameters or any(p.kind is p.VAR_KEYWORD for p in parameters.values())


def run(name: str, function: Callable, pair: StereoPair, depth_range=None) -> Estimate:
    """Call matcher ``function`` on ``pair`` and check its answer; :class:`StereoError` naming ``name``.

    A built-in's own errors pass through; an exception raised inside a user's matcher becomes
    one line ``matcher 'm:f': raised TypeError: ...``.
    """
    kwargs = {"depth_range": depth_range} if depth_range is not None and takes_depth_range(function) else {}
    if name in MATCHERS:
        result = function(pair, **kwargs)
    else:
        try:
            result = function(pair, **kwargs)
        except StereoError:
            raise
        except Exception as error:  # a user's code: its failure is reported by name, not as a traceback
            raise StereoError(f"matcher {name!r}: <call>: raised {type(error).__name__}: {error}") from None
    return Estimate.from_result(result, pair.shape, name)
