"""`ease review FILE...`: open sessions in Rerun. An `.rrd` (the agent's log) opens as it is; an
`.mcap` (a bus recording) is converted to `.rrd` first with Rerun's MCAP support (foxglove images
become images; the JSON topics come along as Rerun's raw MCAP data); a damaged or unfinished
recording is refused with the salvage command, and a conversion has a time limit. With a display the native
viewer opens; without one (or with `--web`) Rerun's web viewer is served on 127.0.0.1."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

from ease_cli.options import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", type=Path, nargs="+", help=".rrd and/or .mcap files")
    parser.add_argument("--web", action="store_true",
                        help="serve the web viewer even where there is a display")
    parser.add_argument("--web-port", type=int, default=9090, help="the web viewer's HTTP port (127.0.0.1)")
    parser.add_argument("--grpc-port", type=int, default=9876, help="the viewer's data port (127.0.0.1)")
    parser.add_argument("--convert-only", action="store_true",
                        help="convert .mcap files to .rrd, print their paths and exit")
    parser.add_argument("--convert-timeout", type=float, metavar="S",
                        help="give up converting one .mcap after S seconds (default: 60 s plus 1 s "
                             "per 10 MB of the file)")


def rerun_cli() -> str:
    """The rerun executable of the installed rerun-sdk (the version the .rrd files were written with)."""
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.is_file() else "rerun"


def convert_timeout(mcap: Path) -> float:
    """How long a conversion may take: Rerun converted 270 MB/s here (214 MB in 0.8 s); a 10 MB/s
    floor leaves room for a slow machine, and a converter stuck on a bad file is still stopped."""
    return 60.0 + mcap.stat().st_size / 10e6


def convert(mcap: Path, timeout: float | None = None) -> Path:
    from firmware_bridge.record.mcap_file import RecordingError, check_readable

    rrd = mcap.with_suffix(".rrd")
    if rrd.is_file() and rrd.stat().st_mtime >= mcap.stat().st_mtime:
        return rrd  # converted (and so checked) before, and the recording has not changed since
    try:
        # Refused here, a damaged file never reaches Rerun's converter, which can spin on one.
        check_readable(mcap)
    except RecordingError as exc:
        raise UsageError(str(exc)) from None
    timeout = convert_timeout(mcap) if timeout is None else timeout
    partial = rrd.with_suffix(".rrd.part")  # renamed into place only when the conversion succeeded
    try:
        returncode, stderr = run_bounded([rerun_cli(), "mcap", "convert", str(mcap), "-o", str(partial)],
                                          timeout)
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise UsageError(f"Rerun could not convert {mcap}: {exc}") from None
    except subprocess.TimeoutExpired:
        partial.unlink(missing_ok=True)
        raise UsageError(f"Rerun did not finish converting {mcap} within {timeout:g} s and was stopped; "
                         "--convert-timeout S gives it longer") from None
    if returncode != 0:
        partial.unlink(missing_ok=True)
        raise UsageError(f"Rerun could not convert {mcap}: {stderr.strip()[-500:]}")
    partial.replace(rrd)
    return rrd


def run_bounded(command: list[str], timeout: float) -> tuple[int, str]:
    """(exit status, stderr) of `command`, killed with all its children after `timeout` s: `rerun`
    is a launcher that runs the converter as a child, and killing only the launcher (as
    subprocess.run's timeout does) would leave the converter spinning."""
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        _, stderr = process.communicate(timeout=timeout)
    except BaseException:  # the timeout, or Ctrl-C: the converter goes too
        with contextlib.suppress(ProcessLookupError):  # the group may be gone already
            os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        raise
    return process.returncode, stderr


def run(args: argparse.Namespace, bus: object) -> int:
    if args.convert_timeout is not None and not args.convert_timeout > 0:
        raise UsageError("--convert-timeout must be positive")
    opened = []
    for path in args.files:
        if not path.is_file():
            raise UsageError(f"{path} does not exist")
        if path.suffix == ".mcap":
            opened.append(convert(path, args.convert_timeout))
        elif path.suffix == ".rrd":
            opened.append(path)
        else:
            raise UsageError(f"{path}: ease review opens .rrd and .mcap files")
    if args.convert_only:
        for path in opened:
            print(path)
        return 0
    display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    command = [rerun_cli(), *(str(p) for p in opened)]
    if args.web or not display:
        command[1:1] = ["--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(args.web_port),
                        "--port", str(args.grpc_port)]
        print(f"ready: serving {', '.join(map(str, opened))} at http://127.0.0.1:{args.web_port} "
              "(open it in a browser on this machine, or forward the port over ssh); Ctrl-C stops",
              flush=True)
    else:
        print(f"ready: opening {', '.join(map(str, opened))} in the Rerun viewer", flush=True)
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
