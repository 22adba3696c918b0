import numpy as np
import pytest

from pointshape.errors import InputError
from pointshape.render import (
    INDEX_RGB,
    LABEL_PALETTE,
    OUTLIER_RGB,
    THUMB_RGB,
    colors_by_height,
    colors_by_label,
    colors_by_station,
    colors_for,
)


def test_station_colors_thumb_red_index_blue():
    c = colors_by_station([1, 2, 1, 0, 3])
    assert c.shape == (5, 3)
    np.testing.assert_allclose(c[0], THUMB_RGB)
    np.testing.assert_allclose(c[1], INDEX_RGB)
    assert c[0, 0] > 0.8 and c[0, 2] < 0.2  # red
    assert c[1, 2] > 0.8 and c[1, 0] < 0.2  # blue
    np.testing.assert_allclose(c[3], OUTLIER_RGB)
    assert not np.allclose(c[4], c[0]) and not np.allclose(c[4], c[1])


def test_station_accepts_column_and_float_integers():
    np.testing.assert_allclose(colors_by_station(np.array([[1.0], [2.0]])), [THUMB_RGB, INDEX_RGB])


@pytest.mark.parametrize("bad", [[1.5, 2.0], np.zeros((3, 2)), ["a", "b"], [np.nan]])
def test_station_bad_input(bad):
    with pytest.raises(InputError):
        colors_by_station(bad)


def test_label_palette_fixed_and_outliers_grey():
    c = colors_by_label([0, 1, -1, 12, 2])
    np.testing.assert_allclose(c[0], LABEL_PALETTE[0])
    np.testing.assert_allclose(c[1], LABEL_PALETTE[1])
    np.testing.assert_allclose(c[2], OUTLIER_RGB)
    np.testing.assert_allclose(c[3], LABEL_PALETTE[0])  # wraps around
    # the first labels are distinct from each other and from the outlier grey
    first = np.vstack([LABEL_PALETTE[:8], OUTLIER_RGB])
    d = np.linalg.norm(first[:, None] - first[None], axis=2)
    assert d[~np.eye(len(first), dtype=bool)].min() > 0.15


def test_height_low_dark_high_bright():
    pts = np.c_[np.zeros((3, 2)), [0.0, 0.5, 1.0]]
    c = colors_by_height(pts)
    assert c.shape == (3, 3)
    assert c[0].sum() < c[2].sum()  # viridis: dark purple to yellow
    np.testing.assert_allclose(
        colors_by_height(np.zeros((4, 3))), np.tile(c[1:2], (4, 1)), atol=0.02
    )  # flat -> middle colour


def test_colors_for_missing_attribute_names_what_exists():
    with pytest.raises(InputError, match="needs the per-point attribute 'label'.*time"):
        colors_for("label", np.zeros((2, 3)), {"time": np.zeros((2, 1))})
    with pytest.raises(InputError, match="unknown color_by"):
        colors_for("rainbow", np.zeros((2, 3)))
    assert colors_for("none", np.zeros((2, 3))).shape == (2, 3)
