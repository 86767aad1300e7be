#!/usr/bin/env bash
# The drivers-only install (`pip install '.[robot]'`, for a robot's own computer) in a fresh
# virtual environment: torch, pybullet, gymnasium, ONNX Runtime and Rerun must be absent, and
# `ease drive` and `ease doctor` must run the emulated robot with what is there. `make test` runs
# this after the suite; it is the proof that the robot's set imports and runs without the rest.
set -euo pipefail
repo="$(cd "$(dirname "$0")/../.." && pwd)"
python="${PYTHON:-python3}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
echo "== the robot install: pip install '.[robot]' in a fresh venv ($work)"
"$python" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet --upgrade pip
"$work/venv/bin/python" -m pip install --quiet "$repo[robot]"
cd "$work"  # away from the repository: only the installed package can be imported
"$work/venv/bin/python" - <<'PY'
import importlib.util, sys
present = [m for m in ("torch", "torchvision", "pybullet", "gymnasium", "onnxruntime", "rerun", "scipy")
           if importlib.util.find_spec(m) is not None]
if present:
    sys.exit(f"the robot install pulled in {present}")
PY
# configs/emulated.toml with its device paths in this run's own folder.
sed "s#/tmp/ease-emulated#$work/dev#g" "$repo/configs/emulated.toml" > "$work/emulated.toml"
EASE_ZENOH_PORT="$("$work/venv/bin/python" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
export EASE_ZENOH_PORT
"$work/venv/bin/ease" drive --config "$work/emulated.toml" --duration 6 > "$work/drive.log" 2>&1 \
    || { cat "$work/drive.log"; echo "robot install: ease drive failed"; exit 1; }
for line in "base    alive" "arm     running" "camera  running"; do
    grep -q "$line" "$work/drive.log" || { cat "$work/drive.log"; echo "robot install: no '$line'"; exit 1; }
done
"$work/venv/bin/ease" doctor --config "$work/emulated.toml" > "$work/doctor.log" 2>&1 \
    || { cat "$work/doctor.log"; echo "robot install: ease doctor failed"; exit 1; }
tail -1 "$work/doctor.log"
echo "robot install: ease drive and ease doctor ran without torch or pybullet"
