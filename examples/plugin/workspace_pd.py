"""The plugin protocol's smallest controller, registered from a script (as from a notebook).

The class is docs/your-controller.md's (issue 23's) workspace PD, word for word. The script
registers it with :func:`fttpnn_pin.control.register_controller` and hands its arguments
to the ``fttpnn-pin`` command line, so every command runs it beside the built-in
controllers::

    python examples/plugin/workspace_pd.py simulate --controller mypd --duration 0.2
    python examples/plugin/workspace_pd.py compare --controllers fttpnn,mypd --duration 0.2

Its run meta say distribution and version "none" (no installed package provides it); an
installed plugin declares an entry point instead (examples/plugin/pyproject.toml).
"""

# The class is the form, character for character (its point: this exact text works);
# ruff's layout and annotation rules would rewrite it, so they are off for it.
# ruff: noqa: E702, ANN001, ANN204

from __future__ import annotations

import sys

import numpy as np

from fttpnn_pin.control import register_controller


# fmt: off
class WorkspacePD:
    name = "mypd"                      # the registry name
    label = "workspace PD (mine)"      # optional: legends and tables
    def __init__(self, params: dict):  # the scenario's [controllers.mypd] table
        self.kp = float(params.get("kp", 400.0)); self.kd = float(params.get("kd", 40.0))
    def start(self, setup) -> None:    # n, m, control period, reference, q(0)
        pass
    def torque(self, m) -> np.ndarray: # m: the measurement record; returns tau, shape (n,)
        return m.J.T @ (self.kp * (m.xd - m.x) + self.kd * (m.dxd - m.dx))

# fmt: on


register_controller(WorkspacePD)  # at import: a spawned study worker registers it too

if __name__ == "__main__":
    from fttpnn_pin.cli.main import main

    sys.exit(main())
