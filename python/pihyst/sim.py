"""The simulated plant (``pihyst.sim.Plant``): the Section IV experiment's actuator chain.

16-bit D/A (0-10 V) -> amplifier (x10) -> rate-dependent PI + dead-zone actuator ->
optional logarithmic creep -> optional second-order dynamics -> interferometer (resolution, Gaussian noise) -> 16-bit
A/D, one sample per period of simulated time (docs/math.md §6, the ffctl ``sim`` backend).
The defaults are the Section III-D plant at a full-range 8 Hz triangle (160 V/s):
ill-conditioned, S_0 = -1.603.
"""

from __future__ import annotations

import os
import warnings
from typing import Any, Mapping, NamedTuple, Optional, Sequence, Union

import numpy as np

from . import _pihyst
from ._pihyst import Compensator, Error, Model

__all__ = ["Plant", "Run", "Track", "LoopRun", "TRACE_FLAGS"]

#: The bits of ``LoopRun.flags`` by name (``"tracking"``, ``"clamped_low"``, ...; docs/ffctl.md).
TRACE_FLAGS = dict(_pihyst.TRACE_FLAGS)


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


class LoopRun(NamedTuple):
    """``Plant.run_loop``: one entry per sample of the loop's trace (the stop ramp included),
    as ffctl's LCM trace has them: ``index``, ``t`` (s), ``desired_um``, ``command_v`` (the D/A
    command), ``measured_um`` (the reading, NaN when none), ``model_um``, ``error_um`` (desired -
    reading, aligned by the sensor delay), ``flags`` (the trace flags, docs/ffctl.md) and
    ``true_um`` (the plant's true displacement at that sample's read); ``stats``: the loop's
    statistics under the ffctl summary's keys (``rmse_um``, ``control``, ...)."""

    index: np.ndarray
    t: np.ndarray
    desired_um: np.ndarray
    command_v: np.ndarray
    measured_um: np.ndarray
    model_um: np.ndarray
    error_um: np.ndarray
    true_um: np.ndarray
    flags: np.ndarray
    stats: dict


class Plant:
    """The simulated plant, sampled at ``rate_hz`` (default 10 kHz).

    ``seed`` seeds the sensor noise. ``model_file`` (a model file's path) or ``model`` (a
    ``pihyst.Model``) makes the plant that model, as ffctl's ``backend.sim.model_file``
    does (docs/ffctl.md): its plays (its weights as the rate-0 weights, its rate slopes when
    the law is on the input's rate), dead zone, creep and output offset; the D/A and the
    amplifier then span its input range, and the sensor its reachable output widened by
    half its span on each side. The keyword options override those and set the rest:
    the D/A and amplifier (``dac_bits``, ``dac_min_v``, ``dac_max_v``, ``amplifier_gain``,
    ``amplifier_min_v``, ``amplifier_max_v``), the sensor (``sensor_noise_um``,
    ``sensor_resolution_um``, ``adc_bits``, ``sensor_min_um``, ``sensor_max_um``,
    ``sensor_offset_um``, ``sensor_delay_samples``), the dynamics (``dynamics``,
    ``natural_frequency_hz``, ``damping_ratio``, ``velocity_filter_s``) and the plant's
    log-law creep (``[backend.sim.creep]``, math.md §8.6: ``creep`` turns it on,
    ``creep_percent_per_decade``, ``creep_min_time_s``, ``creep_max_time_s``,
    ``creep_per_decade``; off by default, as in ffctl). A bad value raises ``pihyst.Error``
    naming the ``backend.sim.*`` field. ``run`` and ``track`` warn (``RuntimeWarning``)
    when readings reach an end of the sensor's range: there the "error" is the sensor's.
    """

    def __init__(
        self,
        seed: int = 1,
        rate_hz: float = 10000.0,
        *,
        model: Optional[Model] = None,
        model_file: Optional[Union[str, os.PathLike]] = None,
        dac_bits: Optional[int] = None,
        dac_min_v: Optional[float] = None,
        dac_max_v: Optional[float] = None,
        amplifier_gain: Optional[float] = None,
        amplifier_min_v: Optional[float] = None,
        amplifier_max_v: Optional[float] = None,
        adc_bits: Optional[int] = None,
        sensor_min_um: Optional[float] = None,
        sensor_max_um: Optional[float] = None,
        sensor_offset_um: Optional[float] = None,
        sensor_delay_samples: Optional[int] = None,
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
        if model is not None and model_file is not None:
            err = Error("sim.Plant: model and model_file both give the actuator: give one")
            err.field = "model_file"
            raise err
        if model_file is not None:
            model = Model.from_toml(os.fspath(model_file))
        if amplifier_gain is not None:  # before the model: the amplifier's range follows from it
            cfg.amplifier_gain = amplifier_gain
        if model is not None:
            cfg.apply_model(model)
        integers = {"dac_bits": (2, 24), "adc_bits": (2, 24), "sensor_delay_samples": (0, 2**31 - 1),
                    "creep_per_decade": (0, 2**31 - 1)}
        for key, value in (
            ("dac_bits", dac_bits),
            ("dac_min_v", dac_min_v),
            ("dac_max_v", dac_max_v),
            ("amplifier_min_v", amplifier_min_v),
            ("amplifier_max_v", amplifier_max_v),
            ("adc_bits", adc_bits),
            ("sensor_min_um", sensor_min_um),
            ("sensor_max_um", sensor_max_um),
            ("sensor_offset_um", sensor_offset_um),
            ("sensor_delay_samples", sensor_delay_samples),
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
            if key in integers and value is not None:
                value = _integer(key, value, *integers[key])
            if value is not None:
                setattr(cfg, key, value)
        self._plant = _pihyst._Plant(cfg, float(rate_hz))

    @classmethod
    def _from_config(cls, config, rate_hz: float = 10000.0) -> "Plant":
        plant = cls.__new__(cls)
        plant._plant = _pihyst._Plant(config, float(rate_hz))
        return plant

    def run_loop(
        self,
        model: Model,
        trajectory: Mapping[str, Any],
        seconds: float,
        *,
        method: str = "singularity-free",
        control: Optional[Mapping[str, Any]] = None,
    ) -> LoopRun:
        """The real loop (ffctl's, unpaced: simulated time) for ``seconds`` on a fresh plant of
        this configuration (the virgin state and the seed's noise; this object's own state is
        left alone), with ``model``'s inverse by ``method`` and, beside it, ``control``: the
        settings of ffctl's ``[control]`` with ``"pid"`` (``[control.pid]``), ``"notch"``
        (``[control.notch]``) and ``"ilc"`` (``[ilc]``) as nested mappings, under the same keys
        (docs/ffctl.md, docs/feedback.md). ``trajectory``: ``[trajectory]``'s keys (``"kind"``:
        triangle, ramps, sines, steps, or csv with the samples ``"t"`` and ``"z"``). Every value
        is checked as ffctl checks it; ``pihyst.Error`` names the key. The GIL is released.

        ``pihyst repro feedback``'s rows are such runs: the same plant
        (``pihyst.repro.feedback_plant``), model, controller and motion give its numbers."""
        d = self._plant.run_loop(model, method, dict(trajectory), float(seconds), None if control is None else dict(control))
        return LoopRun(**d)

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
        before = self._plant.saturated_readings
        out = Run(*self._plant.run(x))
        self._warn_saturated(before, len(out.z))
        return out

    def track(self, z_desired: np.ndarray, compensator: Compensator) -> Track:
        """Feed-forward tracking of ``z_desired`` (µm): each sample ``compensator.step`` gives
        the input (the preview method gets the next turning point from the whole trajectory),
        the plant runs one period. Continues from the compensator's and the plant's current
        state (call ``reset()`` on both for a fresh run). The GIL is released."""
        before = self._plant.saturated_readings
        x, z, zt = self._plant.track(z_desired, compensator)
        self._warn_saturated(before, len(z))
        return Track(x, z, zt, np.asarray(z_desired) - z)

    @property
    def sensor_range(self) -> tuple:
        """The sensor's A/D range ``(sensor_min_um, sensor_max_um)`` (µm)."""
        return tuple(self._plant.sensor_range)

    @property
    def saturated_readings(self) -> int:
        """Readings at an end of the sensor's A/D range since construction or ``reset()``."""
        return self._plant.saturated_readings

    def _warn_saturated(self, before: int, samples: int) -> None:
        n = self._plant.saturated_readings - before
        if n:
            lo, hi = self._plant.sensor_range
            warnings.warn(
                f"sim.Plant: {n} of {samples} readings were at an end of the sensor's range "
                f"[{lo:g}, {hi:g}] um; there z (and the error) is the sensor's "
                "limit, not the position (z_true is): widen sensor_min_um / sensor_max_um",
                RuntimeWarning,
                stacklevel=3,
            )

    def cumulative_weights_at(self, velocity: float) -> Sequence[float]:
        """The plant's cumulative weight sums S_k at input velocity ``velocity`` (V/s)."""
        return self._plant.cumulative_weights_at(float(velocity))

    def record(self, x: np.ndarray, rate_hz: Optional[float] = None) -> dict:
        """A record for ``pihyst.identify``: ``{"t", "x", "z"}`` from ``run(x)`` (t from the
        sample period, x the D/A's applied input, z measured), as ``repro table2`` takes them."""
        r = self.run(x)
        t = np.arange(len(r.z), dtype=float) * self.period
        return {"t": t, "x": r.x_applied, "z": r.z}
