"""`ease review FILE...`: open sessions in Rerun. An `.rrd` (the agent's log) opens as it is; an
`.mcap` (a bus recording) is converted to `.rrd` first with the registry's own decoding
(`ease_agent.review.bus_log`: poses on a top-down map, the true box over the camera, velocities
and sensors as plots, true action changes beside the boundaries), under the agent log's recording
id, so the two open as one recording on one timeline. A damaged or unfinished recording is refused
with the salvage command, and a conversion has a time limit. With a display the native viewer
opens; without one (or with `--web`) the files are served over plain HTTP on 127.0.0.1 and the
address printed opens them in Rerun's web viewer (`ease_agent.review.serving` says why not Rerun's
gRPC proxy)."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ease_cli.options import UsageError

if TYPE_CHECKING:
    import rerun as rr


# The review's modules load Rerun: imported when a review runs, so that `ease` on a robot's
# computer (the [robot] install, without rerun-sdk) starts without them.
def _application() -> str:
    from ease_agent.review import layout

    return layout.APPLICATION


def _rerun_cli() -> str:
    from ease_agent.review.rerun_tool import rerun_cli

    return rerun_cli()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", type=Path, nargs="+", help=".rrd and/or .mcap files")
    parser.add_argument("--web", action="store_true",
                        help="serve the web viewer even where there is a display")
    parser.add_argument("--web-port", type=int, default=9090, help="the web viewer's HTTP port (127.0.0.1)")
    parser.add_argument("--file-port", "--grpc-port", type=int, default=9876,
                        help="the port the .rrd files are served from for the web viewer (127.0.0.1; 0: any)")
    parser.add_argument("--convert-only", action="store_true",
                        help="convert .mcap files to .rrd, print their paths and exit")
    parser.add_argument("--convert-timeout", type=float, metavar="S",
                        help="give up converting one .mcap after S seconds (default: 60 s plus 1 s "
                             "per MB of the file)")


@dataclass(frozen=True)
class Identity:
    """The recording the files of one review share (the agent log's, where one is given)."""

    application_id: str
    recording_id: str | None  # None: each .mcap its own (its file name)
    has_blueprint: bool  # an agent log is among the files, with its layout


def _first_recording(rrd: Path) -> rr.chunk.StoreEntry | None:
    """The first recording `rrd` holds, or None; whatever Rerun's reader raises, raised."""
    import rerun as rr

    recordings = rr.chunk.RrdReader(rrd).recordings()
    return recordings[0] if recordings else None


def identity_of(rrds: list[Path]) -> Identity:
    if not rrds:
        return Identity(_application(), None, False)
    try:
        recording = _first_recording(rrds[0])
    except Exception as exc:  # whatever Rerun's reader raises for a file it cannot read
        raise UsageError(f"{rrds[0]} is not a readable .rrd file ({type(exc).__name__}: {exc})") from None
    if recording is None:
        raise UsageError(f"{rrds[0]} holds no recording")
    return Identity(recording.application_id, recording.recording_id, True)


def convert_timeout(mcap: Path) -> float:
    """How long a conversion may take: ours converted a 60-s session's 60 MB in about 15 s here; a
    1 MB/s floor leaves room for a slow machine, and a converter stuck on a bad file is still stopped."""
    return 60.0 + mcap.stat().st_size / 1e6


def convert(mcap: Path, timeout: float | None = None, identity: Identity | None = None) -> Path:
    from firmware_bridge.record.mcap_file import RecordingError, check_readable

    identity = identity or Identity(_application(), None, False)
    recording_id = identity.recording_id or mcap.stem
    rrd = mcap.with_suffix(".rrd")
    if rrd.is_file() and rrd.stat().st_mtime >= mcap.stat().st_mtime and _recording_id(rrd) == recording_id:
        return rrd  # converted (and so checked) before for this review, and unchanged since
    try:
        # Refused here, a damaged file never reaches the converter.
        check_readable(mcap)
    except RecordingError as exc:
        raise UsageError(str(exc)) from None
    timeout = convert_timeout(mcap) if timeout is None else timeout
    partial = rrd.with_suffix(".rrd.part")  # renamed into place only when the conversion succeeded
    command = [sys.executable, "-m", "ease_agent.review.bus_log", str(mcap), str(partial),
               "--application-id", identity.application_id, "--recording-id", recording_id]
    if identity.has_blueprint:
        command.append("--beside-agent-log")
    try:
        from ease_agent.review.rerun_tool import run_bounded

        returncode, stderr = run_bounded(command, timeout)
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise UsageError(f"could not convert {mcap}: {exc}") from None
    except subprocess.TimeoutExpired:
        partial.unlink(missing_ok=True)
        raise UsageError(f"converting {mcap} did not finish within {timeout:g} s and was stopped; "
                         "--convert-timeout S gives it longer") from None
    if returncode != 0:
        partial.unlink(missing_ok=True)
        raise UsageError(f"could not convert {mcap}: {stderr.strip()[-500:]}")
    partial.replace(rrd)
    return rrd


def _recording_id(rrd: Path) -> str | None:
    try:
        recording = _first_recording(rrd)
    except Exception:  # an unreadable earlier conversion is converted again
        return None
    return recording.recording_id if recording is not None else None


def run(args: argparse.Namespace, bus: object) -> int:
    if args.convert_timeout is not None and not args.convert_timeout > 0:
        raise UsageError("--convert-timeout must be positive")
    for path in args.files:
        if not path.is_file():
            raise UsageError(f"{path} does not exist")
        if path.suffix not in (".rrd", ".mcap"):
            raise UsageError(f"{path}: ease review opens .rrd and .mcap files")
    rrds = [path for path in args.files if path.suffix == ".rrd"]
    identity = identity_of(rrds)
    # The agent's logs first: the viewer shows the recording it reads first.
    mcaps = [path for path in args.files if path.suffix == ".mcap"]
    opened = rrds + [convert(path, args.convert_timeout, identity) for path in mcaps]
    if args.convert_only:
        for path in opened[len(rrds):]:
            print(path)
        return 0
    display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if args.web or not display:
        return _serve_web(opened, args.web_port, args.file_port)
    print(f"ready: opening {', '.join(map(str, opened))} in the Rerun viewer", flush=True)
    return _run_viewer([_rerun_cli(), *(str(p) for p in opened)])


def _serve_web(files: list[Path], web_port: int, file_port: int) -> int:
    from ease_agent.review.serving import FileServer, viewer_address

    try:
        server = FileServer(files, file_port)
    except OSError as exc:
        raise UsageError(f"cannot serve the files on 127.0.0.1:{file_port} ({exc.strerror}); "
                         "--file-port PORT picks another (0: any free one)") from None
    try:
        # Given http addresses, rerun hosts only the viewer's page: no gRPC server, no data held.
        command = [_rerun_cli(), *server.urls, "--web-viewer", "--bind", "127.0.0.1",
                   "--web-viewer-port", str(web_port)]
        print(f"ready: open {viewer_address(web_port, server.urls)} in a browser on this machine "
              f"(or forward ports {web_port} and {server.port} over ssh); serving "
              f"{', '.join(map(str, files))}; Ctrl-C stops", flush=True)
        return _run_viewer(command)
    finally:
        server.close()


def _run_viewer(command: list[str]) -> int:
    # Its own process group: `rerun` is a launcher that starts the viewer binary as a child, and
    # stopping only the launcher would leave the viewer serving.
    try:
        viewer = subprocess.Popen(command, start_new_session=True)
    except OSError as exc:
        raise UsageError(f"cannot start the Rerun viewer ({command[0]}): {exc}") from None
    try:
        return viewer.wait()
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the viewer goes too
        os.killpg(viewer.pid, signal.SIGTERM)
        try:
            viewer.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(viewer.pid, signal.SIGKILL)
        return 0
