"""Golden files (navsim v1.1 outputs) and a builder for hand-made micro-scenes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

#: navsim v1.1's golden results (tests/data/golden_pdm/README.md)
GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden_pdm"


def golden_scenes() -> list[str]:
    if not (GOLDEN / "full").is_dir():
        return []
    return sorted(p.name.replace(".result.json", "") for p in (GOLDEN / "full").glob("*.result.json"))


@pytest.fixture(scope="session")
def golden_dir() -> Path:
    assert (GOLDEN / "full").is_dir(), f"golden files missing from {GOLDEN}"
    return GOLDEN


def box(x: float, y: float, heading: float = 0.0, length: float = 4.6, width: float = 2.0) -> list[list[float]]:
    """Corners FL, RL, RR, FR of a box centred at (x, y)."""
    c, s = np.cos(heading), np.sin(heading)
    out = []
    for lx, ly in (
        (length / 2, width / 2),
        (-length / 2, width / 2),
        (-length / 2, -width / 2),
        (length / 2, -width / 2),
    ):
        out.append([x + c * lx - s * ly, y + s * lx + c * ly])
    return out


def micro_scene(objects=(), speed: float = 8.0, lanes: int = 2, pdm_speed: float | None = None, extra_polygons=()):
    """A straight road along +x: ``lanes`` lanes of 3.5 m (lane 0 centred on y = 0, others to the left) plus one
    oncoming lane; the ego at the origin heading +x at ``speed``.

    Args:
        objects: tuples (token, type, is_agent, unique_velocity, frames) with ``frames`` a function t_index -> corners
            or None (absent).
        pdm_speed: speed of the straight PDM-Closed reference (default: ``speed``).
    """
    from prodrive.scoring.scene import ScoringScene

    half = 1.75
    polys = []
    top = half + (lanes - 1) * 3.5
    polys.append(("rb_fwd", "ROADBLOCK", [[[-100, -half], [200, -half], [200, top], [-100, top]]]))
    for i in range(lanes):
        polys.append(
            (
                f"lane{i}",
                "LANE",
                [[[-100, -half + 3.5 * i], [200, -half + 3.5 * i], [200, half + 3.5 * i], [-100, half + 3.5 * i]]],
            )
        )
    polys.append(("rb_onc", "ROADBLOCK", [[[-100, top], [200, top], [200, top + 3.5], [-100, top + 3.5]]]))
    polys.append(("onc0", "LANE", [[[-100, top], [200, top], [200, top + 3.5], [-100, top + 3.5]]]))
    polys.extend(extra_polygons)
    v = speed if pdm_speed is None else pdm_speed
    pdm = np.zeros((41, 11))
    pdm[:, 0] = v * 0.1 * np.arange(41)
    obs = []
    for t in range(51):
        frame = []
        for tok, typ, is_agent, vel, fn in objects:
            corners = fn(t)
            if corners is not None:
                frame.append(
                    {
                        "token": tok,
                        "type": typ,
                        "polygon": corners,
                        "is_agent_instance": is_agent,
                        "unique_velocity": vel,
                        "unique_heading": 0.0,
                    }
                )
        obs.append(frame)
    ego = np.zeros(11)
    ego[3] = speed
    return ScoringScene.build(
        ego_state=ego,
        time_us=1_000_000,
        pdm_closed_reference=pdm,
        centerline=np.stack([np.linspace(-100, 200, 301), np.zeros(301)], 1),
        polygons=polys,
        route_lane_ids=[f"lane{i}" for i in range(lanes)],
        observation=obs,
    )


def straight(speed: float, lateral: float = 0.0) -> np.ndarray:
    """8 poses at constant ``speed`` along +x (ego frame), ending ``lateral`` m to the left (linear ramp)."""
    t = 0.5 * np.arange(1, 9)
    y = lateral * t / 4.0
    return np.stack([speed * t, y, np.zeros(8)], 1)
