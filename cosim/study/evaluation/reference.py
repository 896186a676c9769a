"""The monolithic reference: the same libraries and the same coupling algorithm, no FMI.

`run_reference(config)` runs the system of ``config.ssp_path`` exactly as the co-simulation
does (`cosim.engine.master.run`, the same `.ssd` wiring, start values, algorithm, time grid and
recorder), but every component is its adapter class called in this process
(`in_process_slave`), not an FMU through fmpy and an FMI binary. A co-simulation and its
reference therefore differ only by what the FMI layer does to the numbers (nothing, to
rounding: tested), and the reference at a fine step is the truth the convergence study
measures the macro step's error against.
"""
from __future__ import annotations

from pathlib import Path

from cosim.engine.interface import load_model_description
from cosim.engine.master import RunConfig, run
from cosim.engine.results import RunResult
from cosim.engine.slave import InProcessSlave
from fmus.adapters import adapter_class
from fmus.inprocess import model_description as adapter_model_description


def _signature(md) -> list[tuple]:
    return [(v.name, v.valueReference, v.causality, v.type) for v in md.modelVariables]


def in_process_slave(name: str, fmu_path: Path, work_dir: Path, model_description=None) -> InProcessSlave:
    """The slave factory of the monolithic reference: for a component whose FMU is one of the
    project's, an :class:`~cosim.engine.slave.InProcessSlave` running the FMU's adapter class
    on the installed libraries, with the model description that class generates.

    ``model_description`` is the FMU's, if read already. ValueError for an FMU that is not one of
    the project's, or whose variables differ from what this checkout's adapter declares (an FMU
    built from other code: rebuild it)."""
    fmu_md = model_description or load_model_description(Path(fmu_path), f"component {name!r}")
    identifier = fmu_md.coSimulation.modelIdentifier
    cls = adapter_class(identifier)
    md = adapter_model_description(identifier)
    if _signature(md) != _signature(fmu_md):
        raise ValueError(f"component {name!r}: {Path(fmu_path).name} declares other variables than the "
                         f"{identifier} adapter of this checkout: rebuild the FMUs (make fmus)")
    return InProcessSlave(name, cls, md, resources=None)


def run_reference(config: RunConfig, observers=(), slave_factory=in_process_slave,
                  work_root: Path | None = None) -> RunResult:
    """Run ``config`` with in-process slaves; results named and shaped like the master's.

    ``slave_factory`` makes them (`in_process_slave`, or a pool of its slaves kept from run to
    run); ``work_root`` is where the run extracts its files (None: a temporary folder).
    ``config.replace`` must name FMUs of this project (an FMU from another tool has no
    in-process model: ValueError)."""
    result = run(config, observers=observers, slave_factory=slave_factory, work_root=work_root)
    result.config["reference"] = True
    return result
