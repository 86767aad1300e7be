import sys

import torch

from ease_agent import checkpoint
from ease_agent.control.controller import ControllerConfig, EaseController
from ease_agent.control.primitives import INDEX
from ease_agent.control.target_filter import TargetFilterConfig
from ease_agent.models import shipped
from sim_twin.env import EaseTrackEnv

torch.set_num_threads(1)
model = checkpoint.load(shipped("ease"), threads=1, backend="onnxruntime")
scenario, seed, frames = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
script = (["turn_left"] * 15 + ["stop"] * 5 + ["turn_right"] * 15 + ["forward"] * 10 + ["stop"] * 5)
sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
from ego2 import RotEgo

for floor, rot in ((0.0, False), (0.5, False), (0.5, True)):
    c = EaseController(model, ControllerConfig(steer="focus", focus_self_motion=floor, target_filter=TargetFilterConfig()))
    if rot: c.self_motion = RotEgo()
    env = EaseTrackEnv(scenario, max_steps=frames, target_actions=("walk",))
    frame, info = env.reset(seed=seed); c.reset()
    from collections import Counter
    on, seen = Counter(), Counter()
    for k in range(frames):
        d = c.decide(frame)
        if info["box"] is not None and d.focus is not None:
            x0, y0, x1, y1 = info["box"]
            act = script[(k - 1) % len(script)] if k else "stop"
            seen[act] += 1
            on[act] += x0 - 16 <= d.focus[0] <= x1 + 16
        frame, _, term, trunc, info = env.step(INDEX[script[k % len(script)]])
    env.close()
    print(scenario, seed, floor, rot, {a: f"{on[a]}/{seen[a]}" for a in seen}, flush=True)
