"""The EASE agent on the bus: one loop, one camera frame at a time, the newest only.

Per frame: the controller (perception, the Kalman target filter, the LSTM-QVal policy or the
focus PID, the frame's depth where the camera gives it, and the search when the target is lost),
the command filter, then the velocity command is published (high priority) before anything else.
Events and keyframes follow on the bus; the Rerun log and any online learning are handed to
worker threads and never delay a command. When no frame comes the loop still ticks at the frame
rate, so the command filter can command a stop (stale frames), and the status says why the agent
is holding. On shutdown it publishes a stop, then leaves.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ease_agent import COMMAND_SOURCE, checkpoint
from ease_agent.control.command_filter import (
    CommandFilter,
    CommandFilterConfig,
    FilteredCommand,
    FilterInputs,
)
from ease_agent.control.controller import ControllerConfig, Decision, EaseController
from ease_agent.perception.publishing import PerceptionPublisher
from ease_agent.review.sample import ReviewSample
from ease_agent.runtime.adaptation import OnlineAdaptation
from ease_agent.runtime.depth_frames import DepthFrames
from ease_agent.runtime.frames import SequenceCounter, UnusableFrame, frame_to_rgb
from ease_agent.runtime.offpath import OffPathWorker
from ease_agent.shipped import DEFAULT_CHECKPOINT
from firmware_bridge.bus.estop import EstopIntake, EstopLatch
from firmware_bridge.bus.messages import AgentState, AgentStatus, PanTiltCommand, RawImage, VelocityCommand
from firmware_bridge.bus.node import Node
from firmware_bridge.bus.topics import FRAME_S, Topic

log = logging.getLogger(__name__)

STOP_REASONS = ("estop", "base_gone", "stale_frames", "cliff", "wheel_drop")


@dataclass(frozen=True)
class AgentConfig:
    checkpoint: Path = DEFAULT_CHECKPOINT
    command_filter: CommandFilterConfig = field(default_factory=CommandFilterConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    learn_online: bool = False
    rerun: Path | None = None
    privacy: bool = True  # no camera images in the Rerun log (keyframes stay)
    #: Nodes that drive the base; the agent stops commanding motion when none of them is alive.
    base_nodes: tuple[str, ...] = ("base_driver", "twin", "emulated_robot")
    tick_s: float = FRAME_S  # the loop's period when no frame arrives
    status_every_s: float = 1.0
    threads: int | None = None
    #: The encoder's backend: ONNX Runtime by default (1.8x faster here, equal within tolerance).
    encoder_backend: str = "onnxruntime"


@dataclass
class AgentCounters:
    frames_in: int = 0
    processed: int = 0
    sequence: SequenceCounter = field(default_factory=SequenceCounter)
    refused: int = 0  # valid frames the models cannot take (depth images)
    step_errors: int = 0  # frames whose processing failed; the base was told to stop
    latencies_ms: list[float] = field(default_factory=list)
    searches: int = 0

    def latency(self, quantile: float) -> float:
        return float(np.quantile(self.latencies_ms, quantile)) if self.latencies_ms else 0.0


class EaseAgent:
    def __init__(self, node: Node, config: AgentConfig) -> None:
        self.config = config
        if config.threads is not None:
            torch.set_num_threads(config.threads)
        model = checkpoint.load(config.checkpoint, threads=config.threads, backend=config.encoder_backend)
        self.controller = EaseController(model, config.controller)
        self.perception = self.controller.perception
        self._warm_up()
        self.command_filter = CommandFilter(config.command_filter)
        self.inputs = FilterInputs()
        self.counters = AgentCounters()
        self.frames = node.subscribe(Topic.CAMERA_COLOR, newest_only=True)
        # Each frame's depth, where the controller uses it and the camera gives it.
        self.depths = (DepthFrames(node.subscribe(Topic.CAMERA_DEPTH, capacity=8))
                       if config.controller.depth is not None else None)
        self.sensors = node.subscribe(Topic.BASE_SENSORS, newest_only=True)
        self.estop = EstopIntake(node, EstopLatch())
        self.nodes = node.watch_nodes()
        self.commands = node.publisher(Topic.BASE_CMD_VEL)
        # The camera head, where the controller turns it (ControllerConfig.head).
        self.head_commands = (node.publisher(Topic.PAN_TILT_COMMAND)
                              if config.controller.head is not None else None)
        self.status = node.publisher(Topic.AGENT_STATUS)
        self.results = PerceptionPublisher(node)
        self.rerun: OffPathWorker[ReviewSample] | None = None
        if config.rerun is not None:
            from ease_agent.review.agent_log import RerunLog

            detector = self.perception.config.detector
            ceiling = math.log(detector.window) if detector.kind == "entropy" else None
            rerun_log = RerunLog(config.rerun, privacy=config.privacy, entropy_ceiling=ceiling)
            self._rerun_log = rerun_log
            self.rerun = OffPathWorker("rerun-log", rerun_log.log, capacity=64)
        self.adaptation = OnlineAdaptation(self.perception.predictor) if config.learn_online else None
        self.action = "stop"
        self.holding_reason = "waiting for the first camera frame"
        self.started = time.monotonic()

    def _warm_up(self, frames: int = 3) -> None:
        """Run the models a few times before the first real frame: torch's first passes are
        several times slower (allocations, kernel selection) and would stall the first commands."""
        size = self.perception.config.encoder.input_size
        blank = np.zeros((size, size, 3), dtype=np.uint8)
        for _ in range(frames):
            self.controller.decide(blank)
        self.controller.reset()

    # -- inputs -------------------------------------------------------------------------------

    def _refresh_inputs(self) -> None:
        while (item := self.sensors.recv(0)) is not None:
            self.inputs.sensors = item.message
        self.estop.take()
        self.inputs.estop = self.estop.latch.latched
        self.inputs.base_alive = any(name in self.nodes.alive for name in self.config.base_nodes)

    def step(self, timeout: float) -> None:
        """Wait up to `timeout` for the newest frame, then command the base once."""
        item = self.frames.recv(timeout=timeout)
        now = time.monotonic()
        self._refresh_inputs()
        if item is None:  # no frame: the filter decides how to stop (stale frames)
            self._command(0.0, 0.0, now)
            return
        frame = item.message
        self.counters.frames_in += 1
        self.counters.sequence.count(frame.header.seq)
        try:
            image = frame_to_rgb(frame)
        except UnusableFrame as exc:
            self.counters.refused += 1
            if self.counters.refused <= 3:
                log.warning("camera frame refused: %s", exc)
            self._command(0.0, 0.0, now)  # no usable frame is no frame: the filter times it out
            return
        bumped = self.inputs.sensors is not None and self.inputs.sensors.bumper.any
        depth = self.depths.for_frame(frame) if self.depths is not None else None
        decision = self.controller.decide(image, frame.header.stamp_ns, bumper=bumped, depth=depth)
        self.counters.searches += decision.searching
        self.inputs.last_frame_at = now
        self.action = decision.primitive.name
        sent = self._command(decision.primitive.linear, decision.primitive.angular, now)
        self.controller.base_commanded(sent.angular, head_moves=not self.holding_reason)
        self._point_head()
        self.counters.latencies_ms.append((time.time_ns() - frame.header.stamp_ns) / 1e6)
        self.counters.processed += 1
        self._after_command(decision, sent, image, frame)

    def _command(self, linear: float, angular: float, now: float) -> FilteredCommand:
        command = self.command_filter.apply(linear, angular, self.inputs, now, self.config.tick_s)
        self.commands.publish(VelocityCommand(linear_x=command.linear, angular_z=command.angular,
                                              source=COMMAND_SOURCE))
        self.holding_reason = ", ".join(r for r in command.reasons if r in STOP_REASONS)
        return command

    def _point_head(self) -> None:
        """The head's pan, after the base's command (its reflex turning against the turn the
        base was sent); none while the agent holds the base (an emergency stop, stale
        frames...): the robot then makes no motion of its own."""
        head = self.controller.head
        if self.head_commands is None or head is None or self.holding_reason:
            return
        self.head_commands.publish(PanTiltCommand(pan=head.pan, tilt=head.config.tilt_rad))

    def _after_command(self, decision: Decision, sent: FilteredCommand, image: np.ndarray,
                       frame: RawImage) -> None:
        """Everything that may wait until the command is out."""
        result = decision.perception
        self.results.publish(result, frame.header.stamp_ns, frame.header.seq)
        if self.rerun is not None:
            self.rerun.submit(ReviewSample(result, image, frame.header.stamp_ns,
                                           self.perception.detector.last_signal, decision.primitive.name,
                                           decision.action, sent.linear, sent.angular))
        if self.adaptation is not None:
            self.adaptation.offer()

    # -- status and the loop ----------------------------------------------------------------

    def status_message(self, state: AgentState | None = None) -> AgentStatus:
        elapsed = max(1e-9, time.monotonic() - self.started)
        if state is None:
            state = AgentState.HOLDING if self.holding_reason else AgentState.RUNNING
        interventions = dict(self.command_filter.interventions)
        if self.counters.searches:
            interventions["search_when_lost"] = self.counters.searches
        depths = self.depths.counters if self.depths is not None else None
        for name, count in (("frames_refused", self.counters.refused),
                            ("sequence_restarts", self.counters.sequence.restarts),
                            ("step_errors", self.counters.step_errors),
                            # Frames that went without depth, though the controller uses it: a
                            # camera without depth counts every frame here.
                            ("frames_without_depth", depths.unpaired if depths else 0),
                            ("depth_frames_refused", depths.refused if depths else 0)):
            if count:
                interventions[name] = count
        if self.rerun is not None and self.rerun.dropped:
            interventions["rerun_items_dropped"] = self.rerun.dropped
        return AgentStatus(
            state=state, reason=self.holding_reason[:256], rate_hz=self.counters.processed / elapsed,
            latency_p50_ms=self.counters.latency(0.5), latency_p99_ms=self.counters.latency(0.99),
            frames_in=self.counters.frames_in, frames_processed=self.counters.processed,
            frames_skipped=self.counters.sequence.skipped, action=self.action, interventions=interventions)

    def run(self, stop: threading.Event, duration: float | None = None) -> None:
        self.status.publish(self.status_message(AgentState.STARTING))
        next_status = time.monotonic() + self.config.status_every_s
        deadline = None if duration is None else time.monotonic() + duration
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            self._guarded_step()
            if time.monotonic() >= next_status:
                self.status.publish(self.status_message())
                next_status += self.config.status_every_s

    def _guarded_step(self) -> None:
        """One step, whose failure on one frame (a bug, an input nobody foresaw) is counted,
        logged and answered with a stop, instead of ending the agent and leaving the base to its
        watchdog."""
        try:
            self.step(timeout=self.config.tick_s)
        except Exception:
            self.counters.step_errors += 1
            if self.counters.step_errors <= 3 or self.counters.step_errors % 100 == 0:
                log.exception("agent step failed (%d so far); commanding a stop", self.counters.step_errors)
            self._publish_stop()

    def _publish_stop(self) -> None:
        """A stop straight to the base, past the command filter (whose state may be what failed)."""
        self.commands.publish(VelocityCommand(linear_x=0.0, angular_z=0.0, source=COMMAND_SOURCE))

    def close(self) -> AgentStatus:
        """Stop the base, say so, and finish the off-path work. Returns the final status."""
        for _ in range(3):  # more than once: a single sample can be lost with a congested link
            self._publish_stop()
        final = self.status_message(AgentState.STOPPED)
        self.status.publish(final)
        if self.rerun is not None:
            self.rerun.close()
            self._rerun_log.close()
        if self.adaptation is not None:
            self.adaptation.close()
        return final
