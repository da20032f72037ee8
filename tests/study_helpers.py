"""What several study tests share: a tiny study file (2 controllers x 2 limits x 2 seeds of
0.01 s, 8 runs: a few seconds)."""

TINY = """[study]
name = "tiny"
controllers = ["fttpnn", "pid"]
seeds = 2
duration = 0.01
[grid]
"actuator.torque_limit" = [200.0, 1000.0]
"""
