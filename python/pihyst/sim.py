"""The simulated plant (``pihyst.sim.Plant``): the Section IV experiment's actuator chain.

16-bit D/A (0-10 V) -> amplifier (x10) -> rate-dependent PI + dead-zone actuator ->
optional logarithmic creep -> optional second-order dynamics -> interferometer (resolution, Gaussian noise) -> 16-bit
A/D, one sample per period of simulated time (docs/math.md §6, the ffctl ``sim`` backend).
The defaults are the Section III-D plant at a full-range 8 Hz triangle (160 V/s):
ill-conditioned, S_0 = -1.603.
"""

from __future__ import annotations

from typing import NamedTuple, Optional, Sequence

import numpy as np

from . import _pihyst
from ._pihyst import Compensator, Model

__all__ = ["Plant", "Run", "Track"]


class Run(NamedTuple):
    """``Plant.run``: the measured displacement (µm, with sensor noise and quantisation),
    the true one (before the sensor) and the input the D/A applied (V, its code)."""

    z: np.ndarray
    z_true: np.ndarray
    x_applied: np.ndarray


class Track(NamedTuple):
    """``Plant.track``: the compensator's input (V), the measured and the true displacement
    (µm); ``error`` is desired - measured, as on the hardware."""

    x: np.ndarray
    z: np.ndarray
    z_true: np.ndarray
    error: np.ndarray


class Plant:
    """The simulated plant, sampled at ``rate_hz`` (default 10 kHz).

    ``seed`` seeds the sensor noise; ``model`` (a rate-independent or rate-dependent
    ``pihyst.Model``) replaces the actuator's play and dead-zone parameters (its weights as
    the rate-0 weights, its rate slopes per V/s of input velocity); the keyword options set
    the sensor and dynamics (``sensor_noise_um``, ``sensor_resolution_um``, ``dynamics``,
    ``natural_frequency_hz``, ``damping_ratio``, ``velocity_filter_s``) and the creep
    (``[backend.sim.creep]``, math.md §8.6: ``creep`` turns it on, ``creep_percent_per_decade``,
    ``creep_min_time_s``, ``creep_max_time_s``, ``creep_per_decade``; off by default, as in
    ffctl). A bad value raises ``pihyst.Error`` naming the ``backend.sim.*`` field.
    """

    def __init__(
        self,
        seed: int = 1,
        rate_hz: float = 10000.0,
        *,
        model: Optional[Model] = None,
        sensor_noise_um: Optional[float] = None,
        sensor_resolution_um: Optional[float] = None,
        dynamics: Optional[bool] = None,
        natural_frequency_hz: Optional[float] = None,
        damping_ratio: Optional[float] = None,
        velocity_filter_s: Optional[float] = None,
        creep: Optional[bool] = None,
        creep_percent_per_decade: Optional[float] = None,
        creep_min_time_s: Optional[float] = None,
        creep_max_time_s: Optional[float] = None,
        creep_per_decade: Optional[int] = None,
    ) -> None:
        """The simulated plant, configured as ffctl's ``[backend.sim]`` (see the class's
        docstring for every argument); a bad value raises ``pihyst.Error``."""
        cfg = _pihyst._PlantConfig.defaults()
        from . import _integer  # pihyst.Error naming the argument, not the binding's TypeError

        cfg.seed = _integer("seed", seed, 0, 2**64 - 1)
        if model is not None:
            cfg.play_thresholds = list(model.thresholds)
            cfg.weight_alpha = list(model.weights)
            cfg.weight_beta = list(model.rate_slopes) if model.rate_dependent else [0.0] * len(model.weights)
            cfg.dz_thresholds = list(model.dz_thresholds)
            cfg.dz_weights = list(model.dz_weights)
        for key, value in (
            ("sensor_noise_um", sensor_noise_um),
            ("sensor_resolution_um", sensor_resolution_um),
            ("dynamics", dynamics),
            ("natural_frequency_hz", natural_frequency_hz),
            ("damping_ratio", damping_ratio),
            ("velocity_filter_s", velocity_filter_s),
            ("creep_enabled", creep),
            ("creep_percent_per_decade", creep_percent_per_decade),
            ("creep_min_time_s", creep_min_time_s),
            ("creep_max_time_s", creep_max_time_s),
            ("creep_per_decade", creep_per_decade),
        ):
            if key == "creep_per_decade" and value is not None:
                value = _integer("creep_per_decade", value, 0, 2**31 - 1)
            if value is not None:
                setattr(cfg, key, value)
        self._plant = _pihyst._Plant(cfg, float(rate_hz))

    @property
    def period(self) -> float:
        """The sample period (s)."""
        return self._plant.period

    @property
    def samples(self) -> int:
        """Samples run since construction or the last ``reset()``."""
        return self._plant.samples

    def reset(self) -> None:
        """Back to time 0: the virgin actuator state and the seed's noise sequence."""
        self._plant.reset()

    def run(self, x: np.ndarray) -> Run:
        """Drive the input ``x`` (V, float64, one value per period; held on the D/A) and read
        the sensor after each period. Continues from the plant's current state. The GIL is
        released."""
        return Run(*self._plant.run(x))

    def track(self, z_desired: np.ndarray, compensator: Compensator) -> Track:
        """Feed-forward tracking of ``z_desired`` (µm): each sample ``compensator.step`` gives
        the input (the preview method gets the next turning point from the whole trajectory),
        the plant runs one period. Continues from the compensator's and the plant's current
        state (call ``reset()`` on both for a fresh run). The GIL is released."""
        x, z, zt = self._plant.track(z_desired, compensator)
        return Track(x, z, zt, np.asarray(z_desired) - z)

    def cumulative_weights_at(self, velocity: float) -> Sequence[float]:
        """The plant's cumulative weight sums S_k at input velocity ``velocity`` (V/s)."""
        return self._plant.cumulative_weights_at(float(velocity))

    def record(self, x: np.ndarray, rate_hz: Optional[float] = None) -> dict:
        """A record for ``pihyst.identify``: ``{"t", "x", "z"}`` from ``run(x)`` (t from the
        sample period, x the D/A's applied input, z measured), as ``repro table2`` takes them."""
        r = self.run(x)
        t = np.arange(len(r.z), dtype=float) * self.period
        return {"t": t, "x": r.x_applied, "z": r.z}
