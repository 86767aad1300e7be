"""The twin's task: the motion primitives (the action set), AD-VAT's reward and its episode
rule. The agent and the harness import the task from here; the twin imports nothing of them."""
