import sys

sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
from collections import Counter

import cv2
import numpy as np
import torch

from ease_agent.control.primitives import INDEX
from ease_agent.perception.ego_motion import EgoMotionResidual
from sim_twin.env import EaseTrackEnv

scenario, seed, frames = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
script = (["turn_left"] * 15 + ["stop"] * 5 + ["turn_right"] * 15 + ["forward"] * 10 + ["stop"] * 5)
env = EaseTrackEnv(scenario, max_steps=frames, target_actions=("walk",))
frame, info = env.reset(seed=seed)
from ego2 import FlowEgo

egos = {"shift": EgoMotionResidual(), "flow": FlowEgo(), "naive": None}
prev = None
on, seen = Counter(), Counter()
for k in range(frames):
    act = script[(k - 1) % len(script)] if k else "stop"
    for name, e in egos.items():
        if e is None:
            if prev is None: r = None
            else:
                r = torch.from_numpy(cv2.resize(np.abs(frame.astype(np.float32) - prev).mean(2), (14, 14), interpolation=cv2.INTER_AREA))
        else:
            r = e.residual(frame, (14, 14))
        if r is None or info["box"] is None: continue
        col = int(torch.argmax(r)) % 14
        x = (col + 0.5) * 16
        x0, _, x1, _ = info["box"]
        seen[name, act] += 1; on[name, act] += x0 - 16 <= x <= x1 + 16
    prev = frame.astype(np.float32)
    frame, _, _, _, info = env.step(INDEX[script[k % len(script)]])
print(scenario, seed, {f"{n}/{a}": f"{on[n,a]}/{seen[n,a]}" for (n, a) in sorted(seen)})
