"""`ease review FILE...`: open sessions in Rerun. An `.rrd` (the agent's log) opens as it is; an
`.mcap` (a bus recording) is converted to `.rrd` first with Rerun's MCAP support (foxglove images
become images; the JSON topics come along as Rerun's raw MCAP data). With a display the native
viewer opens; without one (or with `--web`) Rerun's web viewer is served on 127.0.0.1."""

from __future__ import annotations

import argparse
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


def rerun_cli() -> str:
    """The rerun executable of the installed rerun-sdk (the version the .rrd files were written with)."""
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.is_file() else "rerun"


def convert(mcap: Path) -> Path:
    from firmware_bridge.record.mcap_file import RecordingError, check_readable

    try:
        check_readable(mcap)
    except RecordingError as exc:
        raise UsageError(str(exc)) from None
    rrd = mcap.with_suffix(".rrd")
    if rrd.is_file() and rrd.stat().st_mtime >= mcap.stat().st_mtime:
        return rrd  # converted before, and the recording has not changed since
    partial = rrd.with_suffix(".rrd.part")  # renamed into place only when the conversion succeeded
    try:
        result = subprocess.run([rerun_cli(), "mcap", "convert", str(mcap), "-o", str(partial)],
                                capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as exc:
        partial.unlink(missing_ok=True)
        raise UsageError(f"Rerun could not convert {mcap}: {exc}") from None
    if result.returncode != 0:
        partial.unlink(missing_ok=True)
        raise UsageError(f"Rerun could not convert {mcap}: {result.stderr.strip()[-500:]}")
    partial.replace(rrd)
    return rrd


def run(args: argparse.Namespace, bus: object) -> int:
    opened = []
    for path in args.files:
        if not path.is_file():
            raise UsageError(f"{path} does not exist")
        if path.suffix == ".mcap":
            opened.append(convert(path))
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
