"""The agent's decision for one frame, the same live on the bus and in an evaluation episode:
perception, the Kalman target filter, the LSTM-QVal policy and, while the target is lost, the
search towards where the filter says it went; with a head (`ControllerConfig.head`), the pan
angle that keeps the focus centred."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import torch

from ease_agent.checkpoint import AgentModel
from ease_agent.control.appearance import AppearanceConfig, AppearanceModel
from ease_agent.control.dqn import QPolicy
from ease_agent.control.head import HeadConfig, HeadController, column_after_pan
from ease_agent.control.peak_tracks import PeakTracks, PeakTracksConfig
from ease_agent.control.steering import EXPECTED_DISTANCE_M, PidConfig, Steering, bearing_of, distance_of
from ease_agent.control.target_depth import DepthConfig, TargetDepth
from ease_agent.control.target_filter import TargetFilter, TargetFilterConfig
from ease_agent.perception.error_map import Attention, attention, cell_centre, without_bands
from ease_agent.perception.pipeline import PerceptionResult
from sim_twin.task.primitives import INDEX, Primitive


@dataclass(frozen=True)
class ControllerConfig:
    target_filter: TargetFilterConfig = field(default_factory=TargetFilterConfig)
    #: When the target is lost (no accepted measurement for a while), turn towards where the
    #: Kalman filter says it went instead of following the policy: the paper's implicit memory,
    #: made explicit. Off by default: with this encoder the lost signal is unreliable (docs/control.md).
    search_when_lost: bool = False
    #: Who drives the base: the learned LSTM-QVal policy ("policy", the paper's agent), or a PID
    #: on the Kalman-filtered focus point u_t ("focus": still no label, the error map's own
    #: argmax; its column gives the bearing, its row the distance, and it backs off the bumper).
    steer: Literal["policy", "focus"] = "policy"
    focus_pid: PidConfig = field(default_factory=PidConfig)
    #: The focus PID also keeps the distance, read from the focus point's row (`distance_of`:
    #: the nearer the person, the higher their chest in the image); off, it only turns.
    focus_distance: bool = True
    #: What the focus steering measures u_t from: the error map as perception gives it ("raw"),
    #: or with what spans whole rows taken out first ("bands", `error_map.without_bands`: the
    #: base pitches when it starts or stops, and every horizontal edge then errs across the view).
    focus_measure: Literal["raw", "bands"] = "bands"
    #: Average the (mean-normalised) error maps the focus is measured on over recent frames with
    #: this weight on the past (0: this frame's only): a person's error stays near them from
    #: frame to frame, a band from the base pitching lasts a frame or two. Both defaults are
    #: measured on the headline's 100 sessions: +109 AR over raw, paired (docs/control.md).
    focus_smoothing: float = 0.7
    #: Move the camera head: steady in the world while the base turns, a jump to face the
    #: tracked focus when it nears the edge, the base steering on the focus's bearing from the
    #: base (`control/head.py`); None: the head stays level and ahead, as the paper's agent.
    head: HeadConfig | None = None
    #: Weigh the error map's cells by how much of the tracked spot's colours each holds before
    #: the focus is taken (`control/appearance.py`, learnt from the track's own accepted
    #: measurements, no label); None: every cell as it errs (the default before: docs/control.md,
    #: "Telling the target from another person").
    appearance: AppearanceConfig | None = field(default_factory=AppearanceConfig)
    #: While the track is kept, take the focus within its gate, a cell outside it counting as
    #: erring no more than the gate's strongest (`within_gate`): a person erring more elsewhere
    #: then no longer takes the frame from the tracked one. The value weighs the motion prior
    #: among the gate's cells (0: the strongest of them). None: the view's strongest always, the
    #: default (measured worse: docs/control.md, "Keeping the track's first colours").
    focus_in_gate: float | None = None
    #: Without a head the camera turns with the base: move the Kalman track (and its candidate)
    #: to where the base's turn for the coming frame will show a still point
    #: (`head.column_after_pan`), so the track's velocity is the target's own motion and not the
    #: robot's. Off: the constant-velocity model takes the robot's turn as the target's motion.
    turn_compensation: bool = False
    #: Track every peak of the focus's error map, each with its own Kalman track, the target's
    #: taking only the peak assigned to it (`control/peak_tracks.py`): a passer-by's error is
    #: claimed by their own track instead of dragging the target's. None: the view's strongest
    #: cell is the target's measurement, as before. Set, it takes the place of `focus_in_gate`.
    peak_tracks: PeakTracksConfig | None = None
    #: Use the camera's depth, where frames come with it (`control/target_depth.py`): the PID
    #: keeps the distance the depth says, the focus is kept off the floor and the empty view,
    #: and (in its modes "refuse" and "prefer") a focus much nearer or farther than the target
    #: last was is taken for another person. None, or frames without depth: the image alone.
    #: The focus steering as shipped has it (`focus_steering`); the learned policy does not.
    depth: DepthConfig | None = None

    @classmethod
    def focus_steering(cls, **options: Any) -> ControllerConfig:
        """The focus steering as shipped, with `options` changed: what `ease agent` and `ease
        sim` run by default and the evaluation's `ease_focus_pid` (the PID on u_t, with the
        camera's depth: +67 AR over the image alone on the headline's 100 sessions, paired,
        docs/control.md "The camera's depth")."""
        return cls(**{"steer": "focus", "depth": DepthConfig(), **options})

    def __post_init__(self) -> None:
        if self.steer not in ("policy", "focus"):
            raise ValueError(f"steer must be 'policy' or 'focus', got {self.steer!r}")
        if self.focus_measure not in ("raw", "bands"):
            raise ValueError(f"focus_measure must be 'raw' or 'bands', got {self.focus_measure!r}")
        if not 0.0 <= self.focus_smoothing < 1.0:
            raise ValueError(f"focus_smoothing is a weight in [0, 1), got {self.focus_smoothing}")
        if self.focus_in_gate is not None and not self.focus_in_gate >= 0.0:
            raise ValueError(f"focus_in_gate is a weight, at least 0 (or None), got {self.focus_in_gate}")

    @property
    def focus_measurement(self) -> str:
        """How the focus steering measures u_t and keeps its track, in a few characters
        ("bands/0.7/restart/appearance/anchor0.5"; a track that is not restarted when lost, a
        focus without the colour model or not taken within the gate adds nothing, as before those
        options): what an evaluation's record adds to the checkpoint's identity
        (`policies.policy_model`)."""
        restart = "/restart" if self.target_filter.restart_when_lost else ""
        appearance = f"/{self.appearance.identity}" if self.appearance is not None else ""
        gate = f"/gate{self.focus_in_gate:g}" if self.focus_in_gate is not None else ""
        turn = "/turn" if self.turn_compensation and self.head is None else ""
        peaks = f"/{self.peak_tracks.identity}" if self.peak_tracks is not None else ""
        depth = f"/{self.depth.identity}" if self.depth is not None else ""
        return f"{self.focus_measure}/{self.focus_smoothing:g}{restart}{appearance}{gate}{turn}{peaks}{depth}"


def within_gate(error: torch.Tensor, target: TargetFilter, width: int, height: int, tau: float,
                prior_weight: float) -> Attention | None:
    """The focus on `error` (a cell grid) taken within the kept track's gate
    (`ControllerConfig.focus_in_gate`), or None when the track is not kept or its gate holds no
    cell. A cell outside the gate counts as erring no more than the gate's strongest: a person
    erring more elsewhere no longer outshines the tracked one, while whether the gate's cell
    stands out (the track's `focused_peak_ratio`) is still judged against the whole view, so a
    view where many cells err as much does not make a measurement of it. Among the gate's cells
    the focus is the one of the highest alpha, less `prior_weight` times half its squared
    Mahalanobis distance from the track's prediction (its log motion prior)."""
    if not target.kept:
        return None
    rows, cols = error.shape
    distances = target.predicted_distances(_cell_centres(rows, cols, width, height))
    inside = distances <= target.config.gate
    return focus_within(error, inside.reshape(rows, cols), width, height, tau,
                        0.5 * prior_weight * distances)


def _cell_centres(rows: int, cols: int, width: int, height: int) -> np.ndarray:
    """The pixel centres (x, y) of a rows x cols grid's cells, row by row."""
    return np.array([cell_centre(row, col, rows, cols, width, height)
                     for row in range(rows) for col in range(cols)])


def focus_within(error: torch.Tensor, inside: np.ndarray, width: int, height: int, tau: float,
                 penalty: np.ndarray | None = None) -> Attention | None:
    """The focus on `error` (a cell grid) taken among the cells `inside` marks (a bool grid of its
    shape), or None when it marks none. A cell outside counts as erring no more than the
    strongest inside, so alpha (and so whether the focus stands out) is still judged against the
    whole view. Among the cells inside the focus is the one of the highest log alpha less
    `penalty` (one value per cell, row by row; None: none)."""
    rows, cols = error.shape
    inside = inside.reshape(-1)
    if not inside.any():
        return None
    values = error.flatten().double().numpy()
    capped = np.where(inside, values, np.minimum(values, values[inside].max()))
    scaled = capped / (capped.mean() + 1e-12) / tau  # log alpha, but for a constant
    score = scaled if penalty is None else scaled - penalty
    index = int(np.argmax(np.where(inside, score, -np.inf)))
    alpha = torch.softmax(torch.from_numpy(scaled), dim=0).reshape(rows, cols).to(error.dtype)
    row, col = divmod(index, cols)
    return Attention(alpha, (row, col), cell_centre(row, col, rows, cols, width, height))


@dataclass(frozen=True)
class Decision:
    action: int
    primitive: Primitive
    perception: PerceptionResult
    searching: bool  # the search overrode the policy
    pan: float | None = None  # the head's pan to command (rad, left positive); None: no head
    #: The focus point the target filter was given this frame (pixels, x y); None: none measured.
    focus: tuple[float, float] | None = None


class EaseController:
    def __init__(self, model: AgentModel, config: ControllerConfig | None = None, seed: int = 0) -> None:
        self.config = config or ControllerConfig()
        self.perception = model.perception
        self.primitives = model.primitives.primitives()
        self.policy = QPolicy(model.network, np.random.default_rng(seed))
        #: The policy decides every this many frames and its primitive is held in between, as
        #: the checkpoint was trained; perception (and the search) still run on every frame.
        self.action_repeat = model.action_repeat
        self.target: TargetFilter | None = None
        self.steering = Steering(self.config.focus_pid, self.primitives)
        self._held, self._frames = INDEX["stop"], 0
        self._smoothed: torch.Tensor | None = None
        self.head = HeadController(self.config.head) if self.config.head is not None else None
        self.appearance: AppearanceModel | None = None
        self.peaks: PeakTracks | None = None  # the other spots' tracks (`peak_tracks`)
        self.depth = TargetDepth(self.config.depth, self.config.target_filter.dt) \
            if self.config.depth is not None else None
        #: The base's turn for the coming frame the track was moved by (`turn_compensation`).
        self._compensated_turn = 0.0

    def reset(self) -> None:
        """A new episode: forget the sequence, keep what was learnt."""
        self.perception.reset()
        self.policy.reset()
        self._held, self._frames = INDEX["stop"], 0
        self.steering.reset()
        self._smoothed = None
        if self.head is not None:
            self.head.reset()
        if self.target is not None:
            self.target.reset()
        if self.appearance is not None:
            self.appearance.reset()
        if self.peaks is not None:
            self.peaks.reset()
        if self.depth is not None:
            self.depth.reset()

    def decide(self, image: np.ndarray, stamp_ns: int = 0, bumper: bool = False,
               depth: np.ndarray | None = None) -> Decision:
        """One frame: `image` (H x W x 3 RGB) and, where the camera gives it, its aligned `depth`
        (H x W, metres along the optical axis; used with `ControllerConfig.depth`)."""
        result = self.perception.step(image, stamp_ns)
        height, width = image.shape[:2]
        if self.target is None:
            self.target = TargetFilter(width, height, self.config.target_filter)
        if self.depth is not None and result.cell_error is not None:
            self.depth.see(depth, *result.cell_error.shape,
                           track=self.target.point if self.target.kept else None)
        if self.config.appearance is not None and result.cell_error is not None:
            if self.appearance is None:
                self.appearance = AppearanceModel(*result.cell_error.shape, self.config.appearance)
            self.appearance.see(image)
        focus = self._focus_of(result, width, height)
        colours = self.appearance
        if focus is not None and colours is not None and colours.refuses(focus.cell, self.target.lost):
            focus = None  # another person's colours: not the target however much it errs
        if focus is not None and self.depth is not None and self.depth.refuses(focus.cell):
            focus = None  # nearer or farther than the target was: a passer-by, or the wall
        if self.head is not None and not self.head.looking:
            # The head is jumping: what the error map attends now is the jump's. The frames'
            # average goes on taking these maps (it was dropped when the jump was decided), so
            # the first focus after the jump still comes from a map the jump's diffuse error
            # dominates, which is seldom focused: restarting the average from the first
            # settled frame instead measured worse (docs/control.md, "The camera head").
            focus = None
        self.target.update(focus.point if focus else None, focus.alpha if focus else None)
        if focus is not None and self.appearance is not None and self.target.measured:
            self.appearance.learn(focus.cell)  # what the track took is the target's
        if self.depth is not None:
            self.depth.frame_ended(focus.cell if focus is not None and self.target.measured else None)
        if self.config.steer == "focus":
            self._held = self._towards_focus(width, height, bumper)
        elif self._frames % self.action_repeat == 0:
            self._held = self.policy.act(result.features, result.alpha)
        self._frames += 1
        action = self._held
        searching = self.config.search_when_lost and self.target.lost
        if searching:
            action = INDEX["turn_left"] if self.target.point[0] < width / 2 else INDEX["turn_right"]
        pan = self._point_head(action, width)
        self._compensated_turn = 0.0  # a new frame's turn
        self._compensate_turn(self.primitives[action].angular * self.config.target_filter.dt)
        return Decision(action, self.primitives[action], result, searching, pan,
                        focus.point if focus else None)

    def _point_head(self, action: int, width: int) -> float | None:
        """The head's pan for the coming frame (None without a head), the track moved to where
        the camera's turn in the world will show it, the frames' averaged error map dropped when
        a jump begins (it averaged another view)."""
        if self.head is None:
            return None
        assert self.target is not None
        saccades = self.head.saccades
        base_turn = self.primitives[action].angular * self.config.target_filter.dt
        turned = self.head.step(self.target.point[0] if self.target.started else None, width, base_turn)
        if turned:
            self._camera_panned(turned, width)
        if self.head.saccades != saccades:
            self._smoothed = None
        return self.head.pan

    def _compensate_turn(self, turn: float) -> None:
        """The base will turn by `turn` (rad, left positive) before the next frame: with
        `turn_compensation` and no head, the track moves to where a still point will be seen
        then (the camera turns with the base), less what it was already moved by this frame."""
        if not self.config.turn_compensation or self.head is not None or self.target is None:
            return
        extra, width = turn - self._compensated_turn, self.target.width
        self._compensated_turn = turn
        if extra:
            self._camera_panned(extra, width)

    def _camera_panned(self, turn: float, width: int) -> None:
        """The camera turned by `turn` (rad): the tracks move to where they are seen now."""
        assert self.target is not None

        def column_after(x: float) -> float:
            return column_after_pan(x, width, turn)

        self.target.camera_panned(column_after)
        if self.peaks is not None:
            self.peaks.camera_panned(column_after)

    def base_commanded(self, angular: float, head_moves: bool = True) -> None:
        """The base was sent `angular` (rad/s) for the coming frame instead of the decision's
        primitive's (the live command filter ramps and holds): the head's reflex turns against
        what the base will do. `head_moves` False: the head's command is not sent either (the
        agent holds the robot), so the decision's head step is undone, and the track's move with
        it. Without a head, the track's turn compensation (`turn_compensation`) is corrected to
        the turn the base was sent."""
        if self.head is None:
            self._compensate_turn(angular * self.config.target_filter.dt)
            return
        if self.target is None:
            return
        if head_moves:
            self.head.base_turned(angular * self.config.target_filter.dt)
            return
        turned, width = self.head.turned, self.target.width
        self.head.undo()
        if turned:
            self._camera_panned(-turned, width)

    def _focus_of(self, result: PerceptionResult, width: int, height: int) -> Attention | None:
        """The focus measurement the Kalman filter takes: perception's own attention, or one
        from the error map cleaned as `focus_measure` and `focus_smoothing` say, weighed by the
        track's colours (`appearance`, once the colour model has learnt enough) and taken within
        the kept track's gate (`focus_in_gate`) or, with `peak_tracks`, the peak assigned to the
        target's track among every peak's tracks (None when it has none this frame)."""
        c = self.config
        plain = (c.focus_measure == "raw" and c.focus_smoothing == 0.0 and c.appearance is None
                 and c.focus_in_gate is None and c.peak_tracks is None and c.depth is None)
        if result.cell_error is None or plain:
            return result.attention
        error = without_bands(result.cell_error) if c.focus_measure == "bands" else result.cell_error
        error = error / (error.mean() + 1e-12)
        if c.focus_smoothing > 0.0:
            if self._smoothed is not None:
                error = c.focus_smoothing * self._smoothed + (1 - c.focus_smoothing) * error
            self._smoothed = error
        weights = self.appearance.weights() if self.appearance is not None else None
        if weights is not None:
            error = error * weights
        objects = self.depth.objects() if self.depth is not None else None
        if objects is not None and objects.any():
            # The floor and the empty view are no person: their error (the floor's texture
            # sliding as the base moves) is not a focus. Taken out after the average, so a
            # person's error stays in the average while they cross a cell of floor.
            error = error * torch.from_numpy(objects).to(error.dtype)
        tau = self.perception.config.tau
        if c.peak_tracks is not None and self.target is not None:
            if self.peaks is None:
                self.peaks = PeakTracks(width, height, c.target_filter, c.peak_tracks)
            return self.peaks.target_focus(error, tau, self.target)
        at_target = self.depth.at_target() if self.depth is not None and c.depth is not None \
            and c.depth.mode == "prefer" else None
        if at_target is not None and (preferred := focus_within(error, at_target, width, height, tau)):
            return preferred
        if c.focus_in_gate is not None and self.target is not None:
            gated = within_gate(error, self.target, width, height, tau, c.focus_in_gate)
            if gated is not None:
                return gated
        return attention(error, width, height, tau)

    def _towards_focus(self, width: int, height: int, bumper: bool) -> int:
        """The focus PID's primitive: stand until the filter has a first focus, then turn towards
        the filtered u_t and keep the distance its row says (or, without `focus_distance`, take
        the person to be at the reward's distance), backing away while the bumper is pressed."""
        assert self.target is not None
        if not self.target.started:
            return INDEX["stop"]
        x, y = self.target.point
        distance = distance_of(y, width, height) if self.config.focus_distance else EXPECTED_DISTANCE_M
        if self.depth is not None and self.depth.config.steer and self.depth.distance is not None:
            distance = self.depth.distance  # the depth's reading, where the row's is coarse
        bearing = self.head.base_bearing(x, width) if self.head is not None else bearing_of(x, width)
        return self.steering.steer(bearing, distance, bumper)

