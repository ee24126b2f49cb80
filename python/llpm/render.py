"""Simple RGB pictures of llpm env states, drawn with numpy alone (``render_mode='rgb_array'``)."""

from __future__ import annotations

import numpy as np

SIZE = 400
BACKGROUND = (255, 255, 255)


def _canvas() -> np.ndarray:
    img = np.empty((SIZE, SIZE, 3), dtype=np.uint8)
    img[:] = BACKGROUND
    return img


def _line(img: np.ndarray, p0: np.ndarray, p1: np.ndarray, color: tuple[int, int, int], width: int = 3) -> None:
    """Draws the segment p0→p1 (pixel coordinates x, y) with a square brush."""
    n = int(max(abs(p1[0] - p0[0]), abs(p1[1] - p0[1]))) + 1
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = np.rint(p0[None, :] * (1 - t) + p1[None, :] * t).astype(np.int64)
    h = width // 2
    for dx in range(-h, h + 1):
        for dy in range(-h, h + 1):
            x, y = pts[:, 0] + dx, pts[:, 1] + dy
            ok = (x >= 0) & (x < SIZE) & (y >= 0) & (y < SIZE)
            img[y[ok], x[ok]] = color


def _polyline(img: np.ndarray, pts: np.ndarray, color: tuple[int, int, int], width: int = 1) -> None:
    for a, b in zip(pts[:-1], pts[1:]):
        _line(img, a, b, color, width)


class _View:
    """World (x right, y up) to pixels, fitting a box with a margin."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray) -> None:
        span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-6)) * 1.1
        self.center = (lo + hi) / 2.0
        self.scale = SIZE / span

    def __call__(self, p: np.ndarray) -> np.ndarray:
        q = (np.asarray(p, dtype=np.float64) - self.center) * self.scale
        return np.stack([SIZE / 2 + q[..., 0], SIZE / 2 - q[..., 1]], axis=-1)


def acrobot(state: np.ndarray) -> np.ndarray:
    """Acrobot's two links (state: theta1, theta2, ...), as Gymnasium draws them."""
    img = _canvas()
    view = _View(np.array([-2.2, -2.2]), np.array([2.2, 2.2]))
    t1, t2 = float(state[0]), float(state[1])
    p0 = np.zeros(2)
    p1 = np.array([np.sin(t1), -np.cos(t1)])
    p2 = p1 + np.array([np.sin(t1 + t2), -np.cos(t1 + t2)])
    _line(img, view(np.array([-2.2, 1.0])), view(np.array([2.2, 1.0])), (0, 0, 0), 1)
    _line(img, view(p0), view(p1), (0, 204, 204), 7)
    _line(img, view(p1), view(p2), (0, 204, 204), 7)
    return img


def car(path: np.ndarray, trail: list[tuple[float, float]], state: np.ndarray, half_width: float | None) -> np.ndarray:
    """Top view of the car (state: x, y, yaw, v, ...) on its path, with its trail."""
    img = _canvas()
    view = _View(path.min(axis=0), path.max(axis=0))
    _polyline(img, view(path), (160, 160, 160), 1)
    if len(trail) > 1:
        _polyline(img, view(np.asarray(trail)), (30, 90, 220), 1)
    x, y, yaw = float(state[0]), float(state[1]), float(state[2])
    length = 0.04 * float(np.ptp(path, axis=0).max())
    head = np.array([x + length * np.cos(yaw), y + length * np.sin(yaw)])
    _line(img, view(np.array([x, y])), view(head), (220, 40, 40), 5)
    return img


def quadrotor(obs: np.ndarray) -> np.ndarray:
    """Side view (x, z) of the quadrotor, its arm tilted by the pitch, and the hover target."""
    img = _canvas()
    view = _View(np.array([-3.0, -0.5]), np.array([3.0, 4.5]))
    x, z, pitch = float(obs[0]), float(obs[2]), float(obs[7])
    arm = 0.4 * np.array([np.cos(pitch), -np.sin(pitch)])
    c = np.array([x, z])
    _line(img, view(np.array([-3.0, 0.0])), view(np.array([3.0, 0.0])), (0, 0, 0), 1)
    _line(img, view(c - arm), view(c + arm), (40, 40, 200), 5)
    return img


def standing(name: str, obs: np.ndarray) -> np.ndarray:
    """A stick figure of Hopper / Walker (obs: qpos[1:] then qvel), roughly to scale."""
    img = _canvas()
    view = _View(np.array([-1.0, -0.1]), np.array([1.0, 1.9]))
    z, pitch = float(obs[0]), float(obs[1])
    _line(img, view(np.array([-1.0, 0.0])), view(np.array([1.0, 0.0])), (0, 0, 0), 1)
    down = np.array([np.sin(pitch), -np.cos(pitch)])
    center = np.array([0.0, z])
    hip = center + 0.2 * down
    _line(img, view(center - 0.2 * down), view(hip), (120, 60, 20), 7)
    legs = [obs[2:5]] if name == "hopper-standing" else [obs[2:5], obs[5:8]]
    colors = [(200, 80, 40), (60, 120, 200)]
    for (thigh, leg, foot), color in zip(legs, colors):
        a = pitch + float(thigh)
        knee = hip + 0.45 * np.array([np.sin(a), -np.cos(a)])
        a += float(leg)
        ankle = knee + 0.5 * np.array([np.sin(a), -np.cos(a)])
        a += float(foot)
        toe = ankle + 0.3 * np.array([np.cos(a), np.sin(a)])
        _polyline(img, view(np.stack([hip, knee, ankle, toe])), color, 5)
    return img
