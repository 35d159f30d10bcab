"""What the live view shows and where: entity paths, series styles and the viewer layout.

The recording carries its own layout (a rerun blueprint), so a viewer, a saved ``.rrd``
and a replay all open on the same screen:

- left, one time-series view per measurement (displacement, angular velocity, pressure,
  then any other), each over the last :data:`VISIBLE_WINDOW_S` before the time cursor,
  every sample sent and aggregated min/max on screen when zoomed out;
- right, the displacement spectrum of the growing record (a bar chart whose abscissa is
  the frequency [Hz]), the derived values as they settle, and the run's settings.

Measured channels live under ``measured/<channel>``, the model's true state (simulated
files, on request) under ``truth/<state>`` (the signal's ``kind``); the two never share a
path, and every series name starts with ``measured:`` or ``truth:``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from bench.live.rrd_file import quiet_sink_logs

with quiet_sink_logs():  # rerun's logger reads RUST_LOG as it loads
    import rerun as rr
    import rerun.blueprint as rrb

TIMELINE = "time"  #: simulation time [s after the run's start_time], a duration timeline
TRUTH = "truth"  # as bench.live.blocks.TRUTH: the signal kind that is the model's state
SPECTRUM = "spectrum"
DERIVED = "derived"
SETTINGS_DOCUMENT = "run/settings"
OPERATOR = "operator"
#: The settings log of a served measurement: one line per setting turned while it runs.
EVENTS = "operator/changes"
#: The operator's set points on a served stand: entity name (unit in the name) and label.
OPERATOR_VALUES = (
    ("pressure_bar", "regulator set point [bar abs]"),
    ("tightening_mm", "tightening [mm]"),
)
#: The time-series views follow the cursor over this span [s]: about 20 vibration cycles.
VISIBLE_WINDOW_S = 0.5
#: Derived values: entity name (the contract's JSON key, unit in the name) and label.
DERIVED_VALUES = (
    ("amplitude_mm", "amplitude [mm]"),
    ("frequency_hz", "frequency [Hz]"),
    ("angular_velocity_rpm", "angular velocity [rpm]"),
    ("supply_pressure_bar", "supply pressure [bar abs]"),
)
#: Views for these measurements come first, in this order; any other follows.
MAIN_MEASUREMENTS = ("displacement", "angular_velocity", "pressure")
_TITLES = {"displacement": "displacement", "angular_velocity": "angular velocity", "pressure": "pressure"}
_MEASURED_COLOUR = (31, 119, 180)
_TRUTH_COLOUR = (255, 127, 14)


class Series(Protocol):
    """What the layout needs to know of a signal (``bench.live.blocks.Signal`` is one).

    Read-only attributes, so that a frozen dataclass satisfies it.
    """

    @property
    def kind(self) -> str:
        """"measured" or "truth"."""

    @property
    def name(self) -> str:
        """Channel or state name."""

    @property
    def measurement(self) -> str:
        """Measurement word ("displacement", ...)."""

    @property
    def units(self) -> str:
        """SI unit of the samples."""


def entity_path(kind: str, name: str) -> str:
    """``kind/name`` with ``name`` escaped: a measured file may call a channel "Ch 1 IN-081"."""
    return f"{kind}/{rr.escape_entity_path_part(name)}"


def path_of(series: Series) -> str:
    """Where a signal is shown: ``measured/<channel>`` or ``truth/<state>``."""
    return entity_path(series.kind, series.name)


def derived_path(key: str) -> str:
    """The entity path of a derived value."""
    return f"{DERIVED}/{key}"


def operator_path(key: str) -> str:
    """The entity path of an operator's set point (:data:`OPERATOR_VALUES`)."""
    return f"{OPERATOR}/{key}"


def log_styles(rec: rr.RecordingStream, measured: Sequence[Series], truth: Sequence[Series] = (), *,
               operator: bool = False) -> None:
    """Send the static style of every series: label with its unit, colour, min/max aggregation.

    MinMax keeps an impact's sharp trough visible when a pixel spans many samples; an
    average would wash it out.
    """
    for s in (*measured, *truth):
        colour = _TRUTH_COLOUR if s.kind == TRUTH else _MEASURED_COLOUR
        rec.log(path_of(s), rr.SeriesLines(names=f"{s.kind}: {s.name} [{s.units}]", colors=[colour], widths=[1.0],
                                           aggregation_policy="MinMax"), static=True)
    for key, label in DERIVED_VALUES:
        rec.log(derived_path(key), rr.SeriesLines(names=label, colors=[_MEASURED_COLOUR], widths=[2.0]), static=True)
    for key, label in OPERATOR_VALUES if operator else ():
        rec.log(operator_path(key), rr.SeriesLines(names=label, colors=[_TRUTH_COLOUR], widths=[2.0]), static=True)


def layout(measured: Sequence[Series], truth: Sequence[Series] = (), *, spectrum: str | None = None,
           operator: bool = False, window_s: float = VISIBLE_WINDOW_S) -> rrb.Blueprint:
    """The viewer layout for these signals.

    Parameters
    ----------
    measured, truth : sequence of Series
        Signals as streamed; truth goes into the view of its measurement, beside the channel.
    spectrum : str, optional
        Entity path of the displacement spectrum (a BarChart), if one is sent.
    operator : bool
        Also the operator's set points and the settings log (a served stand, turned while it runs).
    window_s : float
        Span of the time-series views before the time cursor [s].

    Returns
    -------
    rerun.blueprint.Blueprint
    """
    groups: dict[str, list[Series]] = {m: [] for m in MAIN_MEASUREMENTS}
    for s in (*measured, *truth):
        groups.setdefault(s.measurement, []).append(s)
    follow = rrb.TimeAxis(view_range=rr.TimeRange(start=rrb.TimeRangeBoundary.cursor_relative(seconds=-window_s),
                                                  end=rrb.TimeRangeBoundary.cursor_relative()))
    signal_views = [
        rrb.TimeSeriesView(name=f"{_TITLES.get(m, m.replace('_', ' '))} [{members[0].units}]", origin="/",
                           contents=[f"+ /{path_of(s)}" for s in members], axis_x=follow)
        for m, members in groups.items() if members
    ]
    derived = rrb.Grid(*(rrb.TimeSeriesView(name=label, origin=f"/{derived_path(key)}") for key, label in DERIVED_VALUES),
                       grid_columns=2)
    right: list[rrb.Container | rrb.View] = []
    if spectrum is not None:
        right.append(rrb.BarChartView(name="displacement spectrum: line amplitude [m] vs frequency [Hz]",
                                      origin=f"/{spectrum}"))
    right.append(derived)
    if operator:
        right.append(rrb.Horizontal(*(rrb.TimeSeriesView(name=label, origin=f"/{operator_path(key)}")
                                      for key, label in OPERATOR_VALUES),
                                    rrb.TextLogView(name="settings changes", origin=f"/{EVENTS}")))
    right.append(rrb.TextDocumentView(name="run settings", origin=f"/{SETTINGS_DOCUMENT}"))
    shares = ([3.0] if spectrum is not None else []) + [3.0] + ([2.0] if operator else []) + [2.0]
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*signal_views), rrb.Vertical(*right, row_shares=shares), column_shares=[3.0, 2.0]),
        rrb.TimePanel(timeline=TIMELINE, play_state="following"),
    )
