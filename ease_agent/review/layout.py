"""Where everything of a reviewed session goes in Rerun, and the blueprint that shows it.

Both writers use these paths: the agent's log (`agent_log`) and the bus recording's conversion
(`bus_log`). Both write the same application and recording id, so the viewer merges the two files
into one recording, and both time their data on `TIMELINE` (the camera frame's stamp, on the
bus's clock), so the agent's curves and the robot's data are one timeline."""

from __future__ import annotations

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.blueprint.encodings import TextLogColumn, TimelineColumn

from sim_twin.task.primitives import NAMES as PRIMITIVE_NAMES

APPLICATION = "ease_agent"
#: The shared timeline: each datum at its bus stamp (the camera frame's, for the agent's log).
TIMELINE = "time"

# -- the agent's log --------------------------------------------------------------------------
CAMERA = "camera"
CAMERA_IMAGE = "camera/image"  # the frame (never with privacy on)
CAMERA_KEYFRAME = "camera/keyframe"  # with privacy on, the latest keyframe in the frame's place
CAMERA_NOTICE = "camera/notice"  # "camera not recorded": what the view shows instead, and why
ATTENTION = "camera/attention"
FOCUS = "camera/focus"
ERROR_MAP = "cell_error"
PREDICTION_ERROR = "curves/L_E"
ENTROPY = "curves/H_t"
BOUNDARY_MARKS = "curves/boundaries"  # H_t at each detected boundary, drawn as markers
CONTROL = "control"
PRIMITIVE = "control/primitive"  # the chosen motion primitive's index
SENT_LINEAR = "control/sent/linear"  # the filtered velocity sent to the base
SENT_ANGULAR = "control/sent/angular"
EVENTS = "events"
BOUNDARY_LOG = "events/boundary"
ACTION_LOG = "events/action"  # the agent's primitive, each time it changes
KEYFRAME = "events/keyframe"

# -- the bus recording ------------------------------------------------------------------------
TRUE_BOX = "camera/truth_box"  # the twin's box of the target person, over the camera view
CAMERA_DEPTH = "depth/image"  # the camera's depth (`camera/depth`), beside the colour, not over it
MAP = "map"
MAP_ROBOT = "map/robot"  # the twin's true pose of the robot
MAP_TARGET = "map/target"
MAP_ODOMETRY = "map/odometry"  # the wheel odometry, in the twin's frame where it has one
TRUTH = "truth"
IN_VIEW = "truth/in_view"
TARGET_DISTANCE = "truth/distance"
TRUE_ACTION_MARKS = "curves/true_actions"  # where the person's true action changed, beside H_t
TRUE_ACTION_LOG = "events/true_action"
BASE = "base"
COMMAND_LINEAR = "base/cmd_vel/linear"
COMMAND_ANGULAR = "base/cmd_vel/angular"
ODOMETRY_LINEAR = "base/odometry/linear"
ODOMETRY_ANGULAR = "base/odometry/angular"
BUMPER = "base/sensors/bumper"
BATTERY = "base/sensors/battery_voltage"


#: What each plotted series is called in its view's legend (the paths' last parts repeat).
SERIES_NAMES = {
    PRIMITIVE: "primitive: " + ", ".join(f"{i} {name}" for i, name in enumerate(PRIMITIVE_NAMES)),
    SENT_LINEAR: "sent linear (m/s)", SENT_ANGULAR: "sent angular (rad/s)",
    COMMAND_LINEAR: "bus cmd_vel linear", COMMAND_ANGULAR: "bus cmd_vel angular",
    ODOMETRY_LINEAR: "odometry linear", ODOMETRY_ANGULAR: "odometry angular",
    IN_VIEW: "target in view (1/0)", TARGET_DISTANCE: "target distance (m)",
}


def _named(*paths: str) -> dict[str, rr.SeriesLines]:
    return {f"/{path}": rr.SeriesLines(names=SERIES_NAMES[path]) for path in paths}


def time_at(recording: rr.RecordingStream, stamp_ns: int) -> None:
    """Set the shared timeline to a bus stamp, exactly (nanoseconds, not float seconds)."""
    recording.set_time(TIMELINE, timestamp=np.datetime64(int(stamp_ns), "ns"))


def robust_range(values: list[float], skip: int = 30, headroom: float = 1.2) -> tuple[float, float] | None:
    """A y range for L_E that survives the predictor's warm-up: the predictor starts untrained and
    its first errors are up to 10,000x the rest (measured: about 100,000 in a session's first
    seconds), so the range is taken after the first `skip` values, to the 99th percentile."""
    settled = np.asarray(values[skip:] if len(values) > skip else values, dtype=np.float64)
    settled = settled[np.isfinite(settled)]
    if settled.size == 0:
        return None
    top = float(np.percentile(settled, 99)) * headroom
    return (0.0, top) if top > 0 else None


def blueprint(error_range: tuple[float, float] | None = None) -> rrb.Blueprint:
    """What did the agent see, where did it look, why did it decide, and what really happened.

    Left: the camera (or the latest keyframe) with the attention, the focus point and the true
    box; under it the error map (one value per encoder cell), the camera's depth (where the
    recording has it) and the top-down map. Middle: L_E (on
    `error_range`), H_t with the detected boundaries and the true action changes, the chosen
    primitive, the velocities, the target's truth. Right: the events and their keyframes."""
    trail = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.infinite(),
                                 end=rrb.TimeRangeBoundary.cursor_relative())
    boundary_style = {f"/{BOUNDARY_MARKS}": rr.SeriesPoints(markers="cross", colors=[230, 60, 60],
                                                             marker_sizes=6, names="detected boundary"),
                      f"/{TRUE_ACTION_MARKS}": rr.SeriesPoints(markers="diamond", colors=[60, 200, 90],
                                                               marker_sizes=5, names="true action change")}
    # Every plot on one time axis spanning the whole session: left alone, each view chose its own
    # span, and linked without a range they showed a window around the cursor.
    whole = rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite())
    linked = rrb.TimeAxis(link="LinkToGlobal", view_range=whole)
    left = rrb.Vertical(
        rrb.Spatial2DView(origin=CAMERA, name="camera, attention and focus"),
        rrb.Horizontal(
            rrb.TensorView(origin=ERROR_MAP, name="error map (per encoder cell)"),
            rrb.Spatial2DView(origin=CAMERA_DEPTH, name="camera depth"),
            rrb.Spatial2DView(origin=MAP, name="top-down map (m)", time_ranges=[trail]),
        ),
        row_shares=[3, 2],
    )
    middle = rrb.Vertical(
        rrb.TimeSeriesView(origin=PREDICTION_ERROR, name="L_E (prediction error)", axis_x=linked,
                           axis_y=rrb.ScalarAxis(range=error_range, zoom_lock=False)),
        rrb.TimeSeriesView(name="H_t and boundaries", contents=[f"/{ENTROPY}", f"/{BOUNDARY_MARKS}",
                                                                f"/{TRUE_ACTION_MARKS}"],
                           overrides=boundary_style, axis_x=linked),
        # The index's meaning in the title: a legend that long covered the plot.
        rrb.TimeSeriesView(origin=PRIMITIVE, name=f"chosen {SERIES_NAMES[PRIMITIVE]}", axis_x=linked,
                           axis_y=rrb.ScalarAxis(range=(-0.5, len(PRIMITIVE_NAMES) - 0.5), zoom_lock=True),
                           plot_legend=rrb.PlotLegend(visible=False)),
        rrb.TimeSeriesView(name="velocity: sent, commanded, measured",
                           contents=[f"/{CONTROL}/sent/**", f"/{BASE}/cmd_vel/**", f"/{BASE}/odometry/**"],
                           overrides=_named(SENT_LINEAR, SENT_ANGULAR, COMMAND_LINEAR, COMMAND_ANGULAR,
                                            ODOMETRY_LINEAR, ODOMETRY_ANGULAR), axis_x=linked),
        rrb.TimeSeriesView(origin=TRUTH, name="target (twin's truth)",
                           overrides=_named(IN_VIEW, TARGET_DISTANCE), axis_x=linked),
    )
    right = rrb.Vertical(
        # The message first and the entity path hidden: the narrow column showed only the paths.
        # Boundaries, events and true actions; the primitive's changes (many a second) have their plot.
        rrb.TextLogView(origin=EVENTS, name="events", contents=[f"/{EVENTS}/**", f"- /{ACTION_LOG}"],
                        columns=rrb.TextLogColumns(
            timeline_columns=[TimelineColumn(TIMELINE), TimelineColumn("frame", visible=False),
                              TimelineColumn("log_time", visible=False)],
            text_log_columns=[TextLogColumn("LogLevel"), TextLogColumn("Body"),
                              TextLogColumn("EntityPath", visible=False)])),
        rrb.Spatial2DView(origin=KEYFRAME, name="keyframes"),
        row_shares=[1, 1],
    )
    return rrb.Blueprint(rrb.Horizontal(left, middle, right, column_shares=[3, 3, 2]),
                         # Following: the cursor at the newest data, so the views open on the
                         # whole session rather than on its first instant.
                         rrb.TimePanel(timeline=TIMELINE, play_state="following"),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         collapse_panels=False)
