"""Generated highway scenes for property tests: the flat layout of
:mod:`controllers.highway.scene` (every layout the adapter can write: any lane, speed, heading,
vehicles ahead, behind, beside and crossing)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

NAMES = {0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT", 3: "FASTER", 4: "SLOWER"}
finite = dict(allow_nan=False, allow_infinity=False)


@st.composite
def scenes(draw) -> np.ndarray:
    """A flat scene: header, the ego's row, up to 20 others."""
    sim_dt = draw(st.sampled_from([1 / 15, 1 / 5, 0.1]))
    header = [
        sim_dt,
        draw(st.sampled_from([1.0, 0.5])),
        draw(st.floats(3.0, 5.0)),
        draw(st.integers(0, 3)),
        draw(st.integers(0, 3)),
        draw(st.floats(0.0, 40.0)),
        draw(st.integers(-1, 1)),
        20.0,
        30.0,
        3,
        draw(st.integers(0, 3)),  # known_intents
    ]
    heading = draw(st.floats(-0.4, 0.4))
    speed = draw(st.floats(0.0, 40.0))
    ego = [0.0, draw(st.floats(-3.0, 3.0)), speed * np.cos(heading), speed * np.sin(heading)]
    rows = [[*ego, heading, 5.0, 2.0, 0.0]]
    for _ in range(draw(st.integers(0, 20))):
        rows.append([
            draw(st.floats(-120.0, 120.0, **finite)), draw(st.floats(-14.0, 14.0, **finite)),
            draw(st.floats(-10.0, 40.0, **finite)), draw(st.floats(-4.0, 4.0, **finite)),
            draw(st.floats(-np.pi, np.pi)), draw(st.floats(3.0, 12.0)),
            draw(st.floats(1.5, 3.0)), 0.0,
        ])  # fmt: skip
    return np.array(header + [value for row in rows for value in row])
