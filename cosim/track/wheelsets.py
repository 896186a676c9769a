"""Track inputs seen by the four wheelsets of a vehicle running at constant speed.

Geometry (docs/conventions.md): wheelset j sits at ``x_j = s*l + e*l1`` ahead of the car body
centre, with (s, e) = (+1, +1), (+1, -1), (-1, +1), (-1, -1) for j = 1..4 (s: front/rear
bogie, e: leading/trailing wheelset of its bogie). Wheelset 1 is always the leading one; the
order of the others along the track depends on l and l1 (the paper preset, l = 1.25 m and
l1 = 3.5 m, gives 1, 3, 2, 4), so nothing here assumes an order.

Time: the *start position* ``x0`` is the track position of wheelset 1 at t = 0. At time t
[s], wheelset j is at track position ``x0 + V*t - (x_1 - x_j)``: it sees what wheelset 1 saw
``(x_1 - x_j)/V`` seconds earlier.

Outputs at time t, grouped by quantity (index = 4*quantity + (j - 1)), all multiplied by
``scale``:

    0-3    y_a_1..4        alignment [m]
    4-7    theta_cl_1..4   cross-level angle [rad]
    8-11   dy_a_1..4       alignment rate dy_a/dt = V*dy_a/dx [m/s]
    12-15  dtheta_cl_1..4  cross-level rate dtheta_cl/dt = V*dtheta_cl/dx [rad/s]
"""

from __future__ import annotations

import numpy as np

from .. import checks
from .generation import (DEFAULT_SAMPLE_DISTANCE_M, DEFAULT_SPACING_M, DEFAULT_WAVELENGTH_MAX_M,
                         DEFAULT_WAVELENGTH_MIN_M)
from .sources import build_profile, track_source_name
from .spectra import DEFAULT_HALF_CONTACT_DISTANCE_M

#: (s, e) of wheelsets 1..4: s = +1 front bogie, -1 rear; e = +1 leading, -1 trailing.
WHEELSET_SIGNS = ((+1, +1), (+1, -1), (-1, +1), (-1, -1))
#: The 16 output names, in the order of :meth:`TrackInput.outputs_at`.
OUTPUT_NAMES = tuple(
    f"{quantity}_{j}" for quantity in ("y_a", "theta_cl", "dy_a", "dtheta_cl") for j in range(1, 5)
)
#: SI unit of each output, in the same order.
OUTPUT_UNITS = tuple(unit for unit in ("m", "rad", "m/s", "rad/s") for _ in range(4))
#: Travel beyond the stop time the generated profile also covers [s]. A host that sets a stop
#: time cannot step past it (the FMU refuses such a step, as FMI 2.0 says); one that sets none
#: (libcosim) gets the default 10 s stop time, and this margin covers a last step that ends past
#: it. The track is a function of position either way (its profile does not depend on its length).
END_MARGIN_S = 1.0
DEFAULT_SPEED_M_PER_S = 300.0 / 3.6


def wheelset_offsets_m(half_bogie_spacing_m, half_wheelbase_m) -> np.ndarray:
    """Longitudinal positions x_j = s*l + e*l1 of wheelsets 1..4 ahead of the car body centre [m]."""
    l = checks.positive_float("half_bogie_spacing_m", half_bogie_spacing_m)
    l1 = checks.positive_float("half_wheelbase_m", half_wheelbase_m)
    return np.array([s * l + e * l1 for s, e in WHEELSET_SIGNS])


class TrackInput:
    """The 16 track outputs of the Track FMU as a function of time.

    Args (FMU parameter name in brackets):
        spectrum [spectrum]: track source, name or code: 1 "german_low", 2 "german_high",
            4 "csv", 5 "paper_bounded", 6 "paper_verification" (see ``sources``).
        seed [seed]: random seed, integer >= 0 (generated sources).
        wavelength_min_m, wavelength_max_m [wavelength_min, wavelength_max]: band [m].
        speed_m_per_s [V]: vehicle speed V > 0 [m/s] (default 300 km/h).
        half_bogie_spacing_m [l]: l > 0 [m], half the bogie centre spacing.
        half_wheelbase_m [l1]: l1 > 0 [m], half the bogie wheelbase.
        half_contact_distance_m [b]: b > 0 [m], half the wheel-rail contact distance.
        start_position_m [x0]: track position of wheelset 1 at t = 0 [m].
        scale [scale]: factor >= 0 on every output [-] (0 gives a perfect track).
        profile_file [profile_file]: CSV profile path, required for spectrum "csv".
        stop_time_s [stop_time]: end of the run [s], >= 0; sets the track length.
        travel_length_m [track_length]: distance wheelset 1 travels that the profile must
            cover [m]; None or 0 means V*(stop_time_s + END_MARGIN_S).
        spacing_m [spacing]: sample spacing of profiles from a spectrum [m].
        sample_distance_m [sample_distance]: distance between two random samples of the
            paper's inputs [m].

    The profile covers [x0 - (x_1 - x_4), x0 + travel_length_m]. Every parameter is
    validated here; a bad one raises ValueError (FileNotFoundError for a missing file).
    """

    def __init__(self, spectrum="paper_bounded", seed=1, *,
                 wavelength_min_m=DEFAULT_WAVELENGTH_MIN_M, wavelength_max_m=DEFAULT_WAVELENGTH_MAX_M,
                 speed_m_per_s=DEFAULT_SPEED_M_PER_S, half_bogie_spacing_m=1.25, half_wheelbase_m=3.5,
                 half_contact_distance_m=DEFAULT_HALF_CONTACT_DISTANCE_M, start_position_m=0.0,
                 scale=1.0, profile_file="", stop_time_s=10.0, travel_length_m=None,
                 spacing_m=DEFAULT_SPACING_M, sample_distance_m=DEFAULT_SAMPLE_DISTANCE_M):
        self.spectrum = track_source_name(spectrum)
        self.speed_m_per_s = checks.positive_float("speed_m_per_s", speed_m_per_s)
        self.start_position_m = checks.finite_float("start_position_m", start_position_m)
        self.scale = checks.non_negative_float("scale", scale)
        stop_time = checks.non_negative_float("stop_time_s", stop_time_s)
        travel = 0.0 if travel_length_m is None else checks.non_negative_float("travel_length_m", travel_length_m)
        if travel == 0.0:
            travel = self.speed_m_per_s * (stop_time + END_MARGIN_S)
        self.travel_length_m = travel
        self.wheelset_offsets_m = wheelset_offsets_m(half_bogie_spacing_m, half_wheelbase_m)
        #: Distance of each wheelset behind wheelset 1 [m] (0 for wheelset 1).
        self.distance_behind_leading_m = self.wheelset_offsets_m[0] - self.wheelset_offsets_m
        span = float(self.distance_behind_leading_m.max())
        self.profile = build_profile(
            self.spectrum, start_m=self.start_position_m - span, length_m=span + travel,
            seed=seed, wavelength_min_m=wavelength_min_m, wavelength_max_m=wavelength_max_m,
            spacing_m=spacing_m, half_contact_distance_m=half_contact_distance_m,
            sample_distance_m=sample_distance_m, profile_file=profile_file,
        )
        # Hot-path constants: positions are x0 - d_j + V*t, outputs are samples * factor.
        self._position_at_t0_m = self.start_position_m - self.distance_behind_leading_m
        self._factor = (self.scale * np.array([1.0, 1.0, self.speed_m_per_s, self.speed_m_per_s]))[:, None]

    @property
    def delays_s(self) -> np.ndarray:
        """Delay of each wheelset behind wheelset 1 [s]: (x_1 - x_j)/V."""
        return self.distance_behind_leading_m / self.speed_m_per_s

    def positions_at(self, t_s) -> np.ndarray:
        """Track positions of wheelsets 1..4 at time ``t_s`` [s], as an array (4,) [m]."""
        return self._position_at_t0_m + self.speed_m_per_s * t_s

    def outputs_at(self, t_s) -> np.ndarray:
        """The 16 track outputs at time ``t_s`` [s], in the order of ``OUTPUT_NAMES``.

        Raises:
            ValueError: a wheelset is off the profile at that time (or t_s is not finite).
        """
        try:
            samples = self.profile.evaluate(self._position_at_t0_m + self.speed_m_per_s * t_s)
        except ValueError as error:
            raise ValueError(f"track input at t = {t_s!r} s: {error}") from None
        # samples is (wheelset, quantity); transposing groups the outputs by quantity.
        return (samples.T * self._factor).ravel()

    def outputs_over(self, times_s) -> np.ndarray:
        """(len(times_s), 16): ``outputs_at`` at every time [s], from one evaluation of the
        profile (the same products, so the same numbers bit for bit).

        Raises:
            ValueError: a wheelset is off the profile at one of the times.
        """
        times = np.asarray(times_s, dtype=float)
        try:
            samples = self.profile.evaluate(self._position_at_t0_m + self.speed_m_per_s * times[:, None])
        except ValueError as error:
            raise ValueError(f"track input between t = {times.min()!r} s and {times.max()!r} s: {error}") from None
        # samples is (time, wheelset, quantity); as in outputs_at, the outputs grouped by quantity
        return (samples.transpose(0, 2, 1) * self._factor).reshape(times.size, -1)
