import math

import numpy as np
import pytest

from ptm.sim.camera import PanoramaCamera, ViewCutter, roll
from ptm.sim.house import load_house
from ptm.sim.scene import Scene


@pytest.fixture(scope="module")
def scene_and_spot(micro, micro_world):
    spec, grid = load_house(micro_world["envs"], micro_world["houses"][0])
    cells = np.argwhere(grid.navigable)
    x, y = (float(v) for v in grid.centre_of(*cells[len(cells) // 2]))
    with Scene(spec, micro_world["envs"], micro.world.agent_radius_m, micro.world.agent_height_m) as scene:
        yield scene, x, y


@pytest.mark.parametrize(("width", "limit"), [(88, 1.0), (86, 8.0)])  # 90 degrees: 22 whole / 21.5 columns
def test_rendered_heading_equals_rolled_panorama(micro, scene_and_spot, width, limit):
    scene, x, y = scene_and_spot
    camera = PanoramaCamera(micro.camera.model_copy(update={"pano_width": width}))
    at_zero = camera.panorama(scene, x, y, 0.0)
    at_ninety = camera.panorama(scene, x, y, math.pi / 2)
    rolled = roll(at_zero, math.pi / 2)
    error = np.abs(rolled.astype(float) - at_ninety).mean()
    baseline = np.abs(at_zero.astype(float) - at_ninety).mean()
    wrong_way = np.abs(roll(at_zero, -math.pi / 2).astype(float) - at_ninety).mean()
    assert baseline > 10 and wrong_way > 10
    assert error < limit and error < baseline / 4, (error, baseline)


def test_fractional_roll_interpolates_and_full_turn_is_identity():
    rng = np.random.default_rng(0)
    pano = rng.integers(0, 255, (4, 10, 3)).astype(np.uint8)
    assert np.array_equal(roll(pano, 2 * math.pi), pano)
    assert np.array_equal(roll(pano, 2 * math.pi / 10), np.roll(pano, 1, axis=1))
    half = roll(pano.astype(np.float32), math.pi / 10)
    expected = (pano.astype(np.float32) + np.roll(pano, 1, axis=1)) / 2
    assert half == pytest.approx(expected)


def test_views_and_narrow_view_shapes_and_directions(micro):
    cutter = ViewCutter(micro.camera)
    height, width = micro.camera.pano_height, micro.camera.pano_width
    pano = np.zeros((height, width, 3), np.uint8)
    pano[:, : width // 8] = 255  # a stripe just left of the back: 180..225 degrees clockwise of heading
    pano[:, width // 2 - 2 : width // 2 + 2, 1] = 255  # green straight ahead
    views = cutter.views(pano)
    assert views.shape == (4, micro.camera.view_size, micro.camera.view_size, 3)
    centre = micro.camera.view_size // 2
    assert views[0][:, centre - 1 : centre + 1, 1].mean() > 200
    assert views[2][:, :, 0].mean() > views[0][:, :, 0].mean() + 50
    narrow = cutter.narrow(pano)
    assert narrow.shape == (micro.camera.view_size, micro.camera.view_size, 3)
    assert narrow[:, centre - 2 : centre + 2, 1].mean() > 100 and narrow[:, :, 0].max() == 0


def test_views_are_120_degrees_wide_clockwise_from_the_front(micro):
    """A red stripe over the panorama's first 10 of 84 columns (the back, 180 to 222.9 degrees clockwise of the
    heading): view 2 (120..240 degrees) shows all 42.9 degrees of it in its right half, 42.9 / 120 x 32 = 11.43
    of its 32 columns from its centre on; view 3 (210..330) the 12.9 degrees past 210 at its left edge, 3.43
    columns; views 0 and 1 nothing."""
    assert (micro.camera.view_fov_deg, micro.camera.network_views, micro.camera.pano_width) == (120.0, 4, 84)
    height, width, size = micro.camera.pano_height, micro.camera.pano_width, micro.camera.view_size
    pano = np.zeros((height, width, 3), np.uint8)
    pano[:, :10, 0] = 255
    red = ViewCutter(micro.camera).views(pano)[..., 0].mean(axis=1) / 255  # (view, column) red share
    stripe_deg = 10 / width * 360
    assert red[2].sum() == pytest.approx(stripe_deg / 120 * size, abs=0.05)
    assert red[3].sum() == pytest.approx((stripe_deg - 30) / 120 * size, abs=0.05)
    assert red[0].sum() == 0 and red[1].sum() == 0
    assert red[2, : size // 2 - 1].sum() == 0 and red[3, size // 2 :].sum() == 0


def test_panorama_has_the_profile_shape_and_is_not_blank(micro, scene_and_spot):
    scene, x, y = scene_and_spot
    pano = PanoramaCamera(micro.camera).panorama(scene, x, y, 0.3)
    assert pano.shape == (micro.camera.pano_height, micro.camera.pano_width, 3) and pano.dtype == np.uint8
    assert pano.std() > 10


def test_egl_renderer_option_renders_the_same_scene(micro, micro_world, scene_and_spot):
    """The EGL option (software EGL here, a GPU elsewhere) sees what TinyRenderer sees, up to shading."""
    _, x, y = scene_and_spot
    spec, _ = load_house(micro_world["envs"], micro_world["houses"][0])
    camera = PanoramaCamera(micro.camera)
    panoramas = {}
    for renderer in ("tiny", "egl"):
        with Scene(
            spec, micro_world["envs"], micro.world.agent_radius_m, micro.world.agent_height_m, renderer
        ) as scene:
            panoramas[renderer] = camera.panorama(scene, x, y, 0.0).astype(float).mean(axis=2)
    correlation = np.corrcoef(panoramas["tiny"].ravel(), panoramas["egl"].ravel())[0, 1]
    assert panoramas["egl"].std() > 10 and correlation > 0.7, correlation
