"""The native Track FMU keeps its last track over fmi2Reset for a build with the same parameters
and stop time (fmus/c/models/track_irregularity.c, KeptTrack), so that a study's FMUs reused from
run to run do not synthesize the same profile again: the outputs after a reset are those of a
fresh instance bit for bit, whether the track was kept (the same parameters), made again
(another seed, another stop time, another source) or read again from its file (a profile file
is never kept: it may have changed between two runs)."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.track import OUTPUT_NAMES, TRACK_SOURCE_CODES, write_profile_csv
from cosim.track.generation import generate_profile

H = 1e-3
STEPS = 300


@pytest.fixture(scope="module")
def native_track(native_fmu_dir):
    return native_fmu_dir / "TrackIrregularity.fmu"


def _outputs(f, integers: dict, strings: dict | None = None, stop_s: float = 1.0) -> np.ndarray:
    """STEPS rows of every output of ``f`` initialized with these values, then terminated."""
    f.setup_experiment(0.0, stop_s)
    f.set_values(integers)
    for name, text in (strings or {}).items():
        f.slave.setString([f.vr_of[name]], [text])
    f.enter_initialization()
    f.exit_initialization()
    rows = []
    for k in range(STEPS):
        rows.append(f.slave.getReal([f.vr_of[n] for n in OUTPUT_NAMES]))
        f.slave.doStep(k * H, H)
    f.terminate()
    return np.array(rows)


def _fresh(open_fmu, native_track, name: str, **kwargs) -> np.ndarray:
    return _outputs(open_fmu(native_track, instance_name=name), **kwargs)


def test_a_reset_instance_gives_a_fresh_instances_track_kept_or_made_again(native_track, open_fmu):
    german, uniform = TRACK_SOURCE_CODES["german_high"], TRACK_SOURCE_CODES["paper_bounded"]
    reused = open_fmu(native_track, instance_name="reused")
    runs = [({"spectrum": german, "seed": 5}, 1.0),   # made
            ({"spectrum": german, "seed": 5}, 1.0),   # kept
            ({"spectrum": german, "seed": 6}, 1.0),   # another seed: made again
            ({"spectrum": german, "seed": 6}, 2.0),   # another stop time: made again
            ({"spectrum": uniform, "seed": 6}, 2.0),  # another source
            ({"spectrum": uniform, "seed": 6}, 2.0),  # kept
            ({"spectrum": german, "seed": 5}, 1.0)]   # the first again, after others
    got = []
    for i, (integers, stop_s) in enumerate(runs):
        if i:
            reused.reset()
        got.append(_outputs(reused, integers, stop_s=stop_s))
    for i, ((integers, stop_s), rows) in enumerate(zip(runs, got)):
        assert np.array_equal(rows, _fresh(open_fmu, native_track, f"fresh{i}", integers=integers, stop_s=stop_s)), i
    assert np.abs(got[0]).max() > 0 and not np.array_equal(got[0], got[2]) and not np.array_equal(got[3], got[4])


def test_a_profile_file_is_read_again_after_a_reset(native_track, open_fmu, tmp_path):
    path = tmp_path / "profile.csv"
    csv = {"spectrum": TRACK_SOURCE_CODES["csv"]}
    reused = open_fmu(native_track, instance_name="reused")
    write_profile_csv(path, generate_profile("german_low", 4, 400.0, start_m=-30.0))
    first = _outputs(reused, csv, {"profile_file": str(path)})
    write_profile_csv(path, generate_profile("german_low", 7, 400.0, start_m=-30.0))   # the same file, rewritten
    reused.reset()
    second = _outputs(reused, csv, {"profile_file": str(path)})
    assert not np.array_equal(first, second)
    assert np.array_equal(second, _fresh(open_fmu, native_track, "fresh", integers=csv,
                                         strings={"profile_file": str(path)}))
