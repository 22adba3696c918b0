"""The probe and its error path: a broken renderer gives a RenderError, never a crash."""

from __future__ import annotations

import numpy as np
import pytest

from pointshape import render
from pointshape.errors import PointshapeError, RenderError


def _check_unavailable(exc: RenderError, fragment: str) -> None:
    msg = str(exc)
    assert msg.startswith("offscreen rendering unavailable: ")
    assert fragment in msg
    assert (
        "install mesa-vulkan-drivers (apt-get install mesa-vulkan-drivers libvulkan1 libegl1)"
        in msg
    )


@pytest.mark.parametrize(
    ("mode", "fragment"),
    [
        ("abort", "killed by SIGABRT"),
        ("exit", "exited with status 3"),
        ("blank", "without the probe point"),
    ],
)
def test_failing_probe_is_reported_not_fatal(broken_renderer, mode, fragment):
    broken_renderer(mode)
    ok, reason = render.probe()
    assert ok is False and fragment in reason
    with pytest.raises(RenderError) as info:
        render.render_scene(None, clouds=[{"points": np.zeros((1, 3))}])
    assert isinstance(info.value, PointshapeError)
    _check_unavailable(info.value, fragment)
    assert render.probe() == (False, reason)  # cached


def test_missing_vulkan_driver(broken_renderer):
    """The real failure: no Vulkan driver -> Filament aborts the child; the parent reports it."""
    broken_renderer("", var="VK_ICD_FILENAMES", value="/nonexistent/icd.json")
    ok, reason = render.probe()
    assert ok is False
    assert "SIGABRT" in reason and "Vulkan" in reason


def test_worker_start_failure_raises(broken_renderer):
    broken_renderer("abort")
    with pytest.raises(RenderError) as info:
        render.RenderWorker().start()
    _check_unavailable(info.value, "SIGABRT")


def test_probe_ok_after_reset(renderer):
    ok, reason = render.probe()
    assert ok and "Open3D" in reason
