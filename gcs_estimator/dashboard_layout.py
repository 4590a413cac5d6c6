"""The dashboard's Rerun blueprint (layout). Entity paths are shared with :mod:`gcs_estimator.dashboard`.

Layout (three columns):
    left   : 3D vehicle view (world NED, body FRD), event log, link health (tabs)
    middle : roll / pitch / yaw / altitude, desired vs actual; motors applied / commanded
    right  : one panel per estimated parameter (Ixx, Iyy, Izz, mass, wind x/y/z)
"""
from __future__ import annotations

import rerun.blueprint as rrb

TIMELINE = "vehicle_time"

# (key, panel title) — key is the entity name under /params and /truth.
PARAM_PANELS: tuple[tuple[str, str], ...] = (
    ("ixx", "Ixx [kg·m²]"),
    ("iyy", "Iyy [kg·m²]"),
    ("izz", "Izz [kg·m²]"),
    ("mass", "mass [kg]"),
    ("wind_x", "wind torque x (FRD) [N·m]"),
    ("wind_y", "wind torque y (FRD) [N·m]"),
    ("wind_z", "wind torque z (FRD) [N·m]"),
)

ATTITUDE_PANELS: tuple[tuple[str, str], ...] = (
    ("roll", "roll φ [deg]"),
    ("pitch", "pitch θ [deg]"),
    ("yaw", "yaw ψ [deg]"),
)


def make_blueprint(rig_mode: str = "educational") -> rrb.Blueprint:
    """The dashboard layout. ``rig_mode`` only changes the 3D view's title (the rails are data, not layout)."""
    vehicle = rrb.Spatial3DView(
        name=f"vehicle ({rig_mode}) — world NED, body FRD",
        origin="/",
        contents=["/world/**", "/vehicle/**"],
        # camera behind-left of the vehicle and above it (NED: z negative is up), looking at ~0.6 m altitude
        eye_controls=rrb.EyeControls3D(position=[-1.9, -1.5, -1.5], look_target=[0.0, 0.0, -0.6],
                                       eye_up=[0.0, 0.0, -1.0]),
    )
    events = rrb.TextLogView(name="events", origin="/events")
    link = rrb.Tabs(
        rrb.TimeSeriesView(name="link: rx rate [msg/s]", origin="/link/rx_rate"),
        rrb.TimeSeriesView(name="link: latency [ms]", origin="/link/latency"),
        rrb.TimeSeriesView(name="link: rejected (total)", origin="/link/rejected_total"),
        rrb.TimeSeriesView(name="loop p99 [ms]", origin="/link/loop_p99"),
        name="link health",
    )
    left = rrb.Vertical(vehicle, events, link, row_shares=[3, 1.2, 1.5])

    tracking = [
        rrb.TimeSeriesView(name=title, origin=f"/attitude/{key}") for key, title in ATTITUDE_PANELS
    ]
    tracking.append(rrb.TimeSeriesView(name="altitude z up [m]", origin="/altitude"))
    motors = rrb.Horizontal(
        rrb.TimeSeriesView(name="motors applied [0..1]", origin="/motors/applied"),
        rrb.TimeSeriesView(name="motors commanded [0..1]", origin="/motors/commanded"),
    )
    middle = rrb.Vertical(rrb.Grid(*tracking, grid_columns=2), motors, row_shares=[2, 1])

    params = [
        rrb.TimeSeriesView(
            name=title,
            origin="/",
            contents=[f"/params/{key}", f"/truth/{key}"],
        )
        for key, title in PARAM_PANELS
    ]
    right = rrb.Grid(*params, grid_columns=2)

    return rrb.Blueprint(
        rrb.Horizontal(left, middle, right, column_shares=[1.2, 1, 1.2]),
        rrb.TimePanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )
