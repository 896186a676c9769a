"""Swapping a component of the .ssp for another FMU with the same interface (`--replace`)."""
import re
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from pythonfmu.builder import FmuBuilder

from cosim.cli import main as cosim_main
from cosim.engine.master import RunConfig, run
from cosim.study.model.system import write_system_ssp
from fmus.pythonfmu_binary.build import install_into_fmu

GAIN_SLAVE = textwrap.dedent('''
    from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

    class {cls}(Fmi2Slave):
        """A plain skyhook gain, built without the project's adapter base: F = G * v_body."""
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.G = 2.0e5
            self.register_variable(Real("G", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
            for name in {inputs}:
                setattr(self, name, 0.0)
                self.register_variable(Real(name, causality=Fmi2Causality.input))
            for name in ("F_front", "F_rear"):
                setattr(self, name, 0.0)
                self.register_variable(Real(name, causality=Fmi2Causality.output,
                                            getter=(lambda n=name: self.G * getattr(self, "v_body_" + n[2:]))))

        def do_step(self, t, h):
            return True
''')

ALL_INPUTS = ("v_body_front", "v_body_rear", "v_bogie_front", "v_bogie_rear")


def _build(tmp_path, pyfmi2cs_so, cls, inputs):
    script = tmp_path / f"{cls.lower()}_slave.py"
    script.write_text(GAIN_SLAVE.format(cls=cls, inputs=repr(inputs)))
    return install_into_fmu(FmuBuilder.build_FMU(script, dest=tmp_path), pyfmi2cs_so)


@pytest.fixture(scope="module")
def system_ssp(fmu_dir):
    return write_system_ssp(fmu_dir)


def test_replace_the_controller_with_a_gain_fmu(system_ssp, tmp_path, pyfmi2cs_so):
    gain = _build(tmp_path, pyfmi2cs_so, "GainController", ALL_INPUTS)
    r = run(RunConfig(system_ssp, stop_time=0.3, replace={"controller": gain},
                      overrides={"controller": {"G": 3.0e5}},
                      record=["plant.v_body_front", "plant.v_body_rear", "controller.F_front", "controller.F_rear"]))
    assert r.status == "complete"
    assert np.abs(r.column("controller.F_front")).max() > 0
    assert np.allclose(r.column("controller.F_front"), 3.0e5 * r.column("plant.v_body_front"), rtol=1e-12, atol=0)
    assert np.allclose(r.column("controller.F_rear"), 3.0e5 * r.column("plant.v_body_rear"), rtol=1e-12, atol=0)
    assert r.config["replace"] == {"controller": str(gain)}


def test_replace_refuses_an_interface_mismatch_listing_the_differences(system_ssp, tmp_path, pyfmi2cs_so):
    partial = _build(tmp_path, pyfmi2cs_so, "HalfController", ("v_body_front", "v_body_rear"))
    with pytest.raises(ValueError) as err:
        run(RunConfig(system_ssp, stop_time=0.1, replace={"controller": partial}))
    text = str(err.value)
    assert "--replace controller=" in text and "interface differs" in text
    assert "v_bogie_front: missing (input Real [m/s])" in text and "v_bogie_rear: missing" in text


def test_replace_refuses_bad_files_and_names(system_ssp, tmp_path):
    not_a_zip = tmp_path / "broken.fmu"
    not_a_zip.write_text("not an FMU")
    with pytest.raises(ValueError, match="broken.fmu is not an FMU"):
        run(RunConfig(system_ssp, replace={"controller": not_a_zip}))
    with pytest.raises(FileNotFoundError, match="missing.fmu does not exist"):
        run(RunConfig(system_ssp, replace={"controller": tmp_path / "missing.fmu"}))
    with pytest.raises(ValueError, match="--replace brake: no such component"):
        run(RunConfig(system_ssp, replace={"brake": not_a_zip}))


def test_replace_from_the_command_line(system_ssp, tmp_path, pyfmi2cs_so, capsys):
    gain = _build(tmp_path, pyfmi2cs_so, "CliGainController", ALL_INPUTS)
    out = tmp_path / "out"
    assert cosim_main(["run", str(system_ssp), "--replace", f"controller={gain}", "--stop", "0.05",
                       "--out", str(out)]) == 0
    assert (out / "result.csv").exists()
    assert cosim_main(["run", str(system_ssp), "--replace", "controller", "--stop", "0.05"]) == 2
    assert "is not allowed: must be COMPONENT=FMU" in capsys.readouterr().err


def edited_copy(fmu, dest: Path, edit) -> Path:
    """A copy of `fmu` whose modelDescription.xml is `edit(text)`."""
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            dst.writestr(item, data)
    return dest


@pytest.mark.parametrize("edit, message", [
    (lambda xml: re.sub(r'fmiVersion="2.0"', 'fmiVersion="1.0"', xml), "is an FMI 1.0 FMU; only FMI 2.0 is supported"),
    (lambda xml: re.sub(r'fmiVersion="2.0"', 'fmiVersion="3.0"', xml), "is an FMI 3.0 FMU; only FMI 2.0 is supported"),
    (lambda xml: xml.replace("<CoSimulation", "<ModelExchange").replace("</CoSimulation>", "</ModelExchange>"),
     "is not a co-simulation FMU"),
])
def test_replace_refuses_another_fmi_version_or_kind(system_ssp, fmu_dir, tmp_path, edit, message):
    other = edited_copy(fmu_dir / "SkyhookController.fmu", tmp_path / "Other.fmu", edit)
    with pytest.raises(ValueError, match=message):
        run(RunConfig(system_ssp, replace={"controller": other}))


def test_an_fmu_whose_guid_does_not_match_its_binary_fails_at_instantiation(system_ssp, fmu_dir, tmp_path):
    other = edited_copy(fmu_dir / "SkyhookController.fmu", tmp_path / "Other.fmu",
                         lambda xml: re.sub(r'guid="[^"]*"', 'guid="{00000000-0000-0000-0000-000000000000}"', xml))
    r = run(RunConfig(system_ssp, stop_time=0.01, replace={"controller": other}))
    assert r.status == "partial" and r.time.size == 0
    assert "controller" in r.error and "fmi2Instantiate" in r.error and "GUID" in r.error.upper()
