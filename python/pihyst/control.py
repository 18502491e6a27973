"""Feedback and learning blocks of the loop, one by one (docs/feedback.md): ``Pid``, ``Notch``
and ``Ilc``, the C++ classes the loop runs. Their settings take ffctl's key names
(``[control.pid]``, ``[control.notch]``, ``[ilc]``; docs/ffctl.md) and the same checks;
``pihyst.Error`` names the field. To run them in the loop on the simulated plant, give the
same settings to ``pihyst.sim.Plant.run_loop(..., control=...)``.
"""

from __future__ import annotations

from ._pihyst import Ilc, Notch, Pid

__all__ = ["Pid", "Notch", "Ilc"]
