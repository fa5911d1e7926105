"""A small perspective rasteriser for the synthetic cameras (painter's algorithm with OpenCV polygon fills)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from prodrive.geometry.se2 import transform_points_to_frame
from prodrive.world.calibration import CameraCalibration
from prodrive.world.scenery import RenderBox, Surface, indicator_code

NEAR = 0.3  # [m] near clipping plane
_SHIFT = 4  # sub-pixel bits for cv2.fillPoly
SKY_TOP, SKY_HORIZON = np.array([110, 160, 225]), np.array([205, 222, 240])
GROUND = (92, 108, 70)
_LIGHT = np.array([0.35, 0.25, 0.9]) / np.linalg.norm([0.35, 0.25, 0.9])


def clip_near(poly_cam: np.ndarray, near: float = NEAR) -> np.ndarray:
    """Sutherland-Hodgman clip of a (P, 3) camera-frame polygon against z >= near."""
    out = []
    n = len(poly_cam)
    for i in range(n):
        a, b = poly_cam[i], poly_cam[(i + 1) % n]
        ina, inb = a[2] >= near, b[2] >= near
        if ina:
            out.append(a)
        if ina != inb:
            t = (near - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.asarray(out) if out else np.zeros((0, 3))


def _project(cam: CameraCalibration, pts_cam: np.ndarray) -> np.ndarray:
    uv = pts_cam @ cam.intrinsics.T
    return uv[:, :2] / uv[:, 2:3]


def _fill(img: np.ndarray, cam: CameraCalibration, pts_ego: np.ndarray, color) -> None:
    pc = clip_near(cam.ego_to_camera(pts_ego))
    if len(pc) < 3:
        return
    uv = _project(cam, pc)
    if (uv[:, 0].max() < 0) or (uv[:, 0].min() > cam.width) or (uv[:, 1].max() < 0) or (uv[:, 1].min() > cam.height):
        return
    uv = np.clip(uv, -1.0e6, 1.0e6)  # keeps fixed-point coordinates inside int32; exact for on-screen edges
    cv2.fillPoly(
        img,
        [np.round(uv * (1 << _SHIFT)).astype(np.int32)],
        color=tuple(int(c) for c in color),
        lineType=cv2.LINE_AA,
        shift=_SHIFT,
    )


def _background(cam: CameraCalibration) -> np.ndarray:
    img = np.empty((cam.height, cam.width, 3), dtype=np.uint8)
    horizon = int(round(cam.intrinsics[1, 2]))
    rows = np.linspace(0.0, 1.0, max(horizon, 1))[:, None]
    img[:horizon] = (SKY_TOP * (1 - rows) + SKY_HORIZON * rows).astype(np.uint8)[:, None, :]
    img[horizon:] = GROUND
    return img


def _box_faces(b: RenderBox) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, (4, 3) corners, outward normal) of the 5 visible-candidate faces (no bottom), ego frame."""
    L, W, H = b.size
    c, s = np.cos(b.heading), np.sin(b.heading)
    fx, fy = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
    up = np.array([0.0, 0.0, 1.0])
    ctr = b.center

    def corner(i, j, k):
        return ctr + i * L / 2 * fx + j * W / 2 * fy + k * H / 2 * up

    return [
        ("front", np.array([corner(1, -1, -1), corner(1, 1, -1), corner(1, 1, 1), corner(1, -1, 1)]), fx),
        ("rear", np.array([corner(-1, 1, -1), corner(-1, -1, -1), corner(-1, -1, 1), corner(-1, 1, 1)]), -fx),
        ("left", np.array([corner(1, 1, -1), corner(-1, 1, -1), corner(-1, 1, 1), corner(1, 1, 1)]), fy),
        ("right", np.array([corner(-1, -1, -1), corner(1, -1, -1), corner(1, -1, 1), corner(-1, -1, 1)]), -fy),
        ("top", np.array([corner(1, -1, 1), corner(1, 1, 1), corner(-1, 1, 1), corner(-1, -1, 1)]), up),
    ]


def _face_rect(face: np.ndarray, u0: float, u1: float, v0: float, v1: float, eps: np.ndarray) -> np.ndarray:
    """Sub-rectangle of a face in its (u along bottom edge, v up) coordinates in [0, 1], nudged by ``eps``."""
    p0, p1, p3 = face[0], face[1], face[3]
    du, dv = p1 - p0, p3 - p0
    return (
        np.array([p0 + u0 * du + v0 * dv, p0 + u1 * du + v0 * dv, p0 + u1 * du + v1 * dv, p0 + u0 * du + v1 * dv]) + eps
    )


def _decals(b: RenderBox, name: str, face: np.ndarray, normal: np.ndarray) -> list[tuple[np.ndarray, tuple]]:
    eps = normal * 0.02
    out = []
    if b.kind == "vehicle":
        glass = (40, 50, 60)
        if name in ("left", "right"):
            out.append((_face_rect(face, 0.15, 0.8, 0.6, 0.92, eps), glass))
        elif name in ("front", "rear"):
            out.append((_face_rect(face, 0.1, 0.9, 0.58, 0.92, eps), glass))
            left_on, right_on = indicator_code(b.indicator)
            if name == "rear":
                brake = (255, 40, 40) if b.braking else (110, 20, 20)
                # rear face runs from the vehicle's left to its right (u = 0 at the left rear corner)
                out.append((_face_rect(face, 0.03, 0.2, 0.42, 0.52, eps), brake))
                out.append((_face_rect(face, 0.8, 0.97, 0.42, 0.52, eps), brake))
                amber = (255, 170, 0)
                if left_on:
                    out.append((_face_rect(face, 0.03, 0.2, 0.32, 0.41, eps), amber))
                if right_on:
                    out.append((_face_rect(face, 0.8, 0.97, 0.32, 0.41, eps), amber))
            else:
                out.append((_face_rect(face, 0.05, 0.2, 0.38, 0.48, eps), (240, 240, 200)))
                out.append((_face_rect(face, 0.8, 0.95, 0.38, 0.48, eps), (240, 240, 200)))
                if right_on:  # front face runs from the vehicle's right to its left
                    out.append((_face_rect(face, 0.0, 0.08, 0.38, 0.48, eps), (255, 170, 0)))
                if left_on:
                    out.append((_face_rect(face, 0.92, 1.0, 0.38, 0.48, eps), (255, 170, 0)))
    elif b.kind == "pedestrian" and name != "top":
        out.append((_face_rect(face, 0.0, 1.0, 0.0, 0.48, eps), (45, 45, 60)))  # trousers
        out.append((_face_rect(face, 0.15, 0.85, 0.86, 1.0, eps), (220, 180, 150)))  # head
    elif b.kind == "traffic_cone" and name != "top":
        out.append((_face_rect(face, 0.0, 1.0, 0.45, 0.65, eps), (245, 245, 245)))
    elif b.kind == "barrier" and name != "top":
        for k in range(4):
            out.append((_face_rect(face, k / 4 + 0.02, k / 4 + 0.12, 0.1, 0.9, eps), (245, 245, 245)))
    elif b.kind == "building" and name in ("front", "rear", "left", "right"):
        L, _, H = b.size
        floors = max(1, int(H // 3.0))
        glass = (70, 85, 100)
        for k in range(min(floors, 6)):  # window bands, one per storey
            v0 = (k * 3.0 + 1.0) / H
            out.append((_face_rect(face, 0.06, 0.94, v0, min(v0 + 1.2 / H, 0.98), eps), glass))
    elif b.kind == "fence" and name in ("left", "right"):
        out.append((_face_rect(face, 0.0, 1.0, 0.85, 1.0, eps), (80, 80, 80)))
    elif b.kind == "signal" and name == "front" and b.lamp is not None:
        red = b.lamp[0] > 200
        out.append((_face_rect(face, 0.2, 0.8, 0.68 if red else 0.08, 0.92 if red else 0.32, eps), b.lamp))
    return out


MAX_BOX_DISTANCE = 90.0  # [m] boxes further from the camera are not drawn


def _spheres_in_view(cam: CameraCalibration, centers: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(N,) bool: the bounding sphere (ego-frame centre, radius [m]) reaches into the camera's horizontal field of
    view and lies within :data:`MAX_BOX_DISTANCE`."""
    pc = cam.ego_to_camera(centers)  # (N, 3) x right, y down, z forward
    half_tan = 0.5 * cam.width / cam.intrinsics[0, 0]
    ok = (pc[:, 2] > -radius) & (
        np.abs(pc[:, 0]) - radius * np.sqrt(1 + half_tan**2) <= np.maximum(pc[:, 2], 0.0) * half_tan
    )
    return ok & (np.linalg.norm(pc, axis=1) - radius < MAX_BOX_DISTANCE)


def in_frustum(cam: CameraCalibration, boxes: list[RenderBox]) -> list[RenderBox]:
    """The boxes whose bounding sphere reaches into the camera's horizontal field of view (vectorised cull)."""
    if not boxes:
        return []
    ok = _spheres_in_view(
        cam, np.stack([b.center for b in boxes]), 0.5 * np.linalg.norm(np.array([b.size for b in boxes]), axis=1)
    )
    return [b for b, k in zip(boxes, ok) if k]


@dataclass(frozen=True)
class LocalSurface:
    """A ground polygon in the ego frame: (P, 3) exterior and hole rings at z = 0, and its colour."""

    exterior: np.ndarray
    holes: tuple[np.ndarray, ...]
    color: tuple[int, int, int]

    @property
    def sphere(self) -> tuple[np.ndarray, float]:
        lo, hi = self.exterior.min(0), self.exterior.max(0)
        return 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))


def localize_surfaces(ego_pose: np.ndarray, surfaces: list[Surface]) -> list[LocalSurface]:
    """Every surface's rings in the ego frame, in one transform (shared by the eight cameras of a frame)."""
    rings = []
    for s in surfaces:
        rings.append(np.asarray(s.polygon.exterior.coords)[:, :2])
        rings.extend(np.asarray(h.coords)[:, :2] for h in s.polygon.interiors)
    if not rings:
        return []
    flat = transform_points_to_frame(ego_pose, np.concatenate(rings))
    flat = np.concatenate([flat, np.zeros((len(flat), 1))], axis=1)
    parts = np.split(flat, np.cumsum([len(r) for r in rings])[:-1])
    out, i = [], 0
    for s in surfaces:
        n_h = len(s.polygon.interiors)
        out.append(LocalSurface(parts[i], tuple(parts[i + 1 : i + 1 + n_h]), s.color))
        i += 1 + n_h
    return out


def render_camera(
    cam: CameraCalibration, ego_pose: np.ndarray, surfaces: list[Surface] | list[LocalSurface], boxes: list[RenderBox]
) -> np.ndarray:
    """Render one camera image.

    Args:
        cam: the camera. ego_pose: (3,) global rear-axle pose. surfaces: ground polygons in draw order, global
        (:class:`Surface`) or already in the ego frame (:func:`localize_surfaces`). boxes: participants, signal heads
        and roadside structure (ego frame).

    Returns:
        (H, W, 3) uint8 RGB.
    """
    img = _background(cam)
    cam_xy = cam.translation[:2]
    fwd = cam.rotation[:, 2]
    if surfaces and isinstance(surfaces[0], Surface):
        surfaces = localize_surfaces(ego_pose, surfaces)
    if surfaces:
        spheres = [s.sphere for s in surfaces]
        seen = _spheres_in_view(  # conservative: a polygon lies inside its bounding sphere
            cam, np.stack([c for c, _ in spheres]), np.array([r for _, r in spheres])
        )
    for k, s in enumerate(surfaces):
        if not seen[k] or (((s.exterior[:, :2] - cam_xy) @ fwd[:2]) < NEAR).all():
            continue
        _fill(img, cam, s.exterior, s.color)
        for hole in s.holes:
            _fill(img, cam, hole, GROUND)
    cam_pos = cam.translation
    for b in sorted(in_frustum(cam, boxes), key=lambda b: -float(np.linalg.norm(b.center - cam_pos))):
        for name, face, normal in _box_faces(b):
            if float((face.mean(0) - cam_pos) @ normal) >= 0.0:
                continue  # back face
            shade = 0.55 + 0.45 * max(0.0, float(normal @ _LIGHT))
            _fill(img, cam, face, np.clip(np.array(b.color) * shade, 0, 255))
            for poly, color in _decals(b, name, face, normal):
                _fill(img, cam, poly, color)
    return img
