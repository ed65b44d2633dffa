"""The panoramic camera: K pinhole renders stitched into a cylinder, and the views cut from it.

A panorama has `pano_width` columns over 360 degrees with the agent's heading at the centre column;
column u looks `(u + 0.5 - W/2) * 360/W` degrees clockwise of the heading. Rows follow the cylinder's
height with square pixels (focal f = W / 2pi), so 128 x 342 spans about 99 degrees vertically.
Turning the agent is a column roll, `roll`; the views the networks see are cylindrical crops.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from ptm.config import CameraParams
from ptm.sim.scene import Scene

_EDGE_MARGIN_PX = 2


class PanoramaCamera:
    """Renders panoramas from a scene with one `cv2.remap` over the stitched pinhole views."""

    def __init__(self, params: CameraParams) -> None:
        self.params = params
        height, width, views = params.pano_height, params.pano_width, params.render_views
        self.focal = width / (2.0 * math.pi)
        half_span = math.pi / views
        self.view_width = 2 * math.ceil(self.focal * math.tan(half_span)) + 2 * _EDGE_MARGIN_PX
        self.view_height = 2 * math.ceil(height / 2 / math.cos(half_span)) + 2 * _EDGE_MARGIN_PX
        self.vertical_fov_deg = math.degrees(2 * math.atan(self.view_height / 2 / self.focal))
        azimuth = (np.arange(width) + 0.5 - width / 2) / self.focal  # clockwise of the heading
        rise = (np.arange(height) + 0.5 - height / 2) / self.focal  # downwards on the unit cylinder
        self.view_offsets = np.arange(views) * 2 * half_span  # clockwise offset of each render
        index = np.round(azimuth / (2 * half_span)).astype(int) % views
        beta = (azimuth - self.view_offsets[index] + math.pi) % (2 * math.pi) - math.pi
        map_x = index * self.view_width + (self.view_width / 2 - 0.5) + self.focal * np.tan(beta)
        map_y = (self.view_height / 2 - 0.5) + self.focal * rise[:, None] / np.cos(beta)[None, :]
        self._map_x = np.broadcast_to(map_x, (height, width)).astype(np.float32)
        self._map_y = map_y.astype(np.float32)

    def render_views(self, scene: Scene, x: float, y: float, heading: float) -> list[np.ndarray]:
        """The K raw pinhole renders of a panorama, left to right."""
        eye = (x, y, self.params.camera_height_m)
        return [
            scene.render(
                eye,
                heading - offset,
                self.view_width,
                self.view_height,
                self.vertical_fov_deg,
                self.params.near_m,
                self.params.far_m,
            )
            for offset in self.view_offsets
        ]

    def stitch(self, views: list[np.ndarray]) -> np.ndarray:
        """Warp K pinhole renders into the cylinder."""
        return cv2.remap(
            np.concatenate(views, axis=1), self._map_x, self._map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )

    def panorama(self, scene: Scene, x: float, y: float, heading: float = 0.0) -> np.ndarray:
        """An RGB panorama (pano_height, pano_width, 3) at (x, y) centred on `heading` (radians, CCW)."""
        return self.stitch(self.render_views(scene, x, y, heading))


def roll(panorama: np.ndarray, delta_theta: float) -> np.ndarray:
    """The panorama seen after turning `delta_theta` radians counter-clockwise (fractional columns lerp)."""
    width = panorama.shape[1]
    shift = delta_theta / (2 * math.pi) * width
    whole = math.floor(shift)
    frac = shift - whole
    if frac < 1e-6:
        return np.roll(panorama, whole, axis=1)
    mixed = (1.0 - frac) * np.roll(panorama, whole, axis=1).astype(np.float32) + frac * np.roll(
        panorama, whole + 1, axis=1
    ).astype(np.float32)
    return np.rint(mixed).astype(panorama.dtype) if panorama.dtype == np.uint8 else mixed.astype(panorama.dtype)


def _crop_maps(
    pano_height: int, pano_width: int, centre: float, fov: float, size: int
) -> tuple[np.ndarray, np.ndarray]:
    focal = pano_width / (2 * math.pi)
    angles = centre + (np.arange(size) + 0.5 - size / 2) * fov / size
    cols = (angles * focal + pano_width / 2 - 0.5) % pano_width
    rows = np.clip((np.arange(size) + 0.5) * pano_height / size - 0.5, 0, pano_height - 1)
    map_x = np.broadcast_to(cols[None, :], (size, size)).astype(np.float32)
    map_y = np.broadcast_to(rows[:, None], (size, size)).astype(np.float32)
    return map_x, map_y


class ViewCutter:
    """Cuts the square views the networks take out of a panorama: cylindrical crops, full height.

    Our choice where the paper is brief: a 120-degree crop of the cylinder, resized to view_size square,
    rather than a pinhole re-projection (which would need more vertical field than the panorama holds).
    """

    def __init__(self, params: CameraParams) -> None:
        self.params = params
        fov = math.radians(params.view_fov_deg)
        spacing = 2 * math.pi / params.network_views
        self._maps = [
            _crop_maps(params.pano_height, params.pano_width, index * spacing, fov, params.view_size)
            for index in range(params.network_views)
        ]
        self._narrow = _crop_maps(
            params.pano_height, params.pano_width, 0.0, math.radians(params.sptm_fov_deg), params.view_size
        )

    @staticmethod
    def _cut(panorama: np.ndarray, maps: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        return cv2.remap(panorama, maps[0], maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)

    def views(self, panorama: np.ndarray) -> np.ndarray:
        """The network views (network_views, size, size, 3): front, then 90-degree steps clockwise."""
        return np.stack([self._cut(panorama, maps) for maps in self._maps])

    def front(self, panorama: np.ndarray) -> np.ndarray:
        """The front network view alone (size, size, 3)."""
        return self._cut(panorama, self._maps[0])

    def narrow(self, panorama: np.ndarray) -> np.ndarray:
        """The narrow forward view of the SPTM baseline (size, size, 3)."""
        return self._cut(panorama, self._narrow)
