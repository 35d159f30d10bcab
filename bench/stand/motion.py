"""The device on its supply, ready to integrate: what a run simulates before any instrument observes it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.device.params import Device
from bench.device.solver import Integrator
from bench.stand.instruments import Instruments, stream_rng
from bench.stand.running import SET_POINT_DT, model_start
from bench.stand.settings import RunSettings


@dataclass(frozen=True, kw_only=True, eq=False)
class DeviceMotion:
    """The device on its supply, ready to integrate: what a run simulates before any instrument.

    Attributes
    ----------
    device : Device
    table : numpy.ndarray
        The regulator's set-point [Pa] every :data:`bench.stand.running.SET_POINT_DT` [s] from t = 0 (seeded).
    fs_int : float
        Internal (analogue-world) sample rate of the integrator's output [Hz].
    integrator : Integrator
        Not yet advanced; its rows are the model's state (``bench.device.model.STATE_NAMES``).
    """

    device: Device
    table: np.ndarray
    fs_int: float
    integrator: Integrator


def device_motion(settings: RunSettings, instruments: Instruments) -> DeviceMotion:
    """The device, its supply and its integrator for ``settings`` (instruments from :func:`stand_instruments`).

    The instruments do not act on the device, so the motion is the same whether or not
    the instruments then observe it: the map's fast path integrates exactly a run's truth.
    """
    device = settings.device()
    supply = instruments.supply_for(settings)
    table = supply.set_point_table(settings.duration, SET_POINT_DT, stream_rng(settings.seed, "supply"))
    analyser = instruments.analyser
    fs_int = analyser.sample_rate * analyser.oversampling
    y0, params, atol = model_start(settings, device, supply.line(), table[0])
    integrator = Integrator(y0, params, table, settings.duration, fs_int, atol=atol,
                            hose=settings.hose() is not None)
    return DeviceMotion(device=device, table=table, fs_int=fs_int, integrator=integrator)
