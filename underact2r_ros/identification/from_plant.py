"""Identify any arm you can step from Python: an object with the Plant protocol (``t``, ``x``, ``step(tau, dt)``).

The same steps as ``identify`` (cli/identify.py) on a simulated arm and ``~/identify`` on a real one: the excitation,
a rest, a held-out excitation with other phases, the fit, and the validation of the belief and of the found arm
on the held-out run. Nothing here needs the project's own plant: a wrapper around another simulator, a hardware
driver with a blocking ``step``, or a recording replayed as a plant all work.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from underact2r_ros.core.interfaces import Plant
from underact2r_ros.core.model import ArmParams
from underact2r_ros.core.sensors import Sensor
from underact2r_ros.errors import ConfigError
from underact2r_ros.identification.excitation import Excitation, experiment, held_out, nth_excitation
from underact2r_ros.identification.fit import Identified, Validation, fit, validate
from underact2r_ros.identification.recording import Recording
from underact2r_ros.identification.settings import ExcitationSettings, FitSettings

REST_SPEED = 1e-6  # rad/s: both joints slower than this count as at rest before the held-out run


@dataclass(frozen=True)
class PlantIdentification:
    """identified: the fit; recording, held_out: the (first) excitation and the held-out one as measured; before,
    after: the belief and the found arm (behind the found drive) predicting the held-out run open loop;
    recordings: every excitation fitted (settings.excitations of them, the first is recording)."""

    identified: Identified
    recording: Recording
    held_out: Recording
    before: Validation
    after: Validation
    recordings: tuple[Recording, ...] = ()


def rest(plant: Plant, rate_hz: float, *, seconds: float) -> bool:
    """Zero torque until both joints are still (|q̇| < REST_SPEED) or seconds (s) pass; True if they are still."""
    def still() -> bool:
        x = plant.x
        return abs(x[2]) < REST_SPEED and abs(x[3]) < REST_SPEED

    for _ in range(int(math.ceil(seconds * rate_hz))):
        if still():
            return True
        plant.step(0.0, 1.0 / rate_hz)
    return still()


def excite(plant: Plant, settings: ExcitationSettings, belief: ArmParams, rate_hz: float, *,
           sensor_of: Callable[[int], Sensor | None], settle_s: float) -> list[Recording]:
    """settings.excitations excitations run back to back on plant (the k-th with nth_excitation's phases, measured
    through sensor_of(k)), each later one after a rest of up to settle_s (s): its first dwell waits for what is
    left. Ends after the first that faults (the last recording's fault)."""
    recs: list[Recording] = []
    for k in range(settings.excitations):
        if k:
            rest(plant, rate_hz, seconds=settle_s)
        recs.append(experiment(plant, Excitation(nth_excitation(settings, k), belief), rate_hz, sensor_of(k)))
        if recs[-1].fault:
            break
    return recs


def _check_ran(rec: Recording) -> None:
    if rec.fault:
        raise ConfigError("excitation", f"the excitation stopped: {rec.fault}")


def identify_plant(plant: Plant, belief: ArmParams, *, rate_hz: float = 250.0,
                   excitation: ExcitationSettings | None = None, fit_settings: FitSettings | None = None,
                   sensor: Sensor | None = None, settle_s: float = 10.0) -> PlantIdentification:
    """Excite plant (torque held per period at rate_hz) excitation.excitations times (each after a rest of up to
    settle_s, the later ones with other phases: nth_excitation), rest it, excite it again with the held-out
    settings, fit the first ones together.

    belief: the arm as believed (the excitation's tracking law and the fit's prior); sensor: measures both runs
    (None: the plant's exact state); settle_s (s): the longest rest allowed between the runs. ConfigError when an
    excitation stops on its speed limit or the arm does not come to rest; the fit's own errors when the data do not
    identify the arm.
    """
    settings = excitation if excitation is not None else ExcitationSettings()
    if fit_settings is not None:
        fs = fit_settings
    else:  # through encoders, breakaways are dated to the encoder's count
        fs = FitSettings(resolution=sensor.model.resolution(0)) if sensor is not None else FitSettings()
    fitted = tuple(excite(plant, settings, belief, rate_hz, sensor_of=lambda k: sensor, settle_s=settle_s))
    _check_ran(fitted[-1])
    # The held-out run is predicted from its first state, so it must start at rest.
    if not rest(plant, rate_hz, seconds=settle_s):
        raise ConfigError("settle_s", f"the arm did not come to rest within {settle_s:g} s after the excitations")
    held = experiment(plant, Excitation(held_out(settings), belief), rate_hz, sensor)
    _check_ran(held)
    ident = fit(fitted, belief, fs)
    drive = ident.effects.drive if ident.effects is not None else None
    found = {"delay": drive.delay, "lag": drive.lag} if drive is not None else {}
    return PlantIdentification(ident, fitted[0], held, validate(belief, held), validate(ident.arm, held, **found),
                               fitted)
