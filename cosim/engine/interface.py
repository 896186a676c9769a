"""Interface checks for swapping one FMU of the system for another (`cosim run --replace`).

A replacement must offer every variable the system uses of the original under the same name,
causality, type and unit: the connected inputs and outputs, and the parameters the `.ssd` sets.
Extra variables are fine; a missing unit on either side is taken on trust (many exporters
write none), two declared units must agree.
"""
from __future__ import annotations

import math
import numbers
import threading
import zipfile
from pathlib import Path
from xml.etree import ElementTree

from fmpy import read_model_description

from .atomic import file_digest

#: fmi2Integer (and an Enumeration's value) is a 32-bit int.
INT32_RANGE = (-2**31, 2**31 - 1)


#: The model descriptions read so far in this process, by their FMU file's SHA-256 (at most
#: _DESCRIPTIONS_KEPT, the oldest dropped first): every run of a study extracts the same FMUs into
#: a folder of its own, and reading their descriptions again (zip, XML) was a third of a short
#: run's time outside its steps. Shared read-only: no caller changes a description.
_DESCRIPTIONS: dict[str, object] = {}
_DESCRIPTIONS_KEPT = 32
_DESCRIPTIONS_LOCK = threading.Lock()


def load_model_description(path: Path, label: str, shown: str | None = None):
    """The FMU's model description, or a ValueError naming the file and what is wrong;
    ``shown`` is the file as the user knows it (an .ssp's member, ``system.ssp!resources/X.fmu``,
    rather than where it was extracted), else ``path``. One read per file content and process."""
    path = Path(path)
    shown = str(path) if shown is None else shown
    if not path.is_file():
        raise FileNotFoundError(f"{label}: {shown} does not exist")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{label}: {shown} is not an FMU (not a zip archive)")
    digest = file_digest(path)
    md = _DESCRIPTIONS.get(digest)
    if md is None:
        md = _read_model_description(path, label, shown)
        with _DESCRIPTIONS_LOCK:
            while len(_DESCRIPTIONS) >= _DESCRIPTIONS_KEPT:
                del _DESCRIPTIONS[next(iter(_DESCRIPTIONS))]
            _DESCRIPTIONS[digest] = md
    return md


def _read_model_description(path: Path, label: str, shown: str):
    # The version first, from the root element alone: fmpy reads each version with its own
    # schema and fails on the wrong one with a message that does not say "version".
    try:
        with zipfile.ZipFile(path) as archive, archive.open("modelDescription.xml") as xml:
            version = next(ElementTree.iterparse(xml, events=("start",)))[1].get("fmiVersion")
    except (KeyError, ElementTree.ParseError, zipfile.BadZipFile, StopIteration) as err:
        raise ValueError(f"{label}: {shown} has no readable modelDescription.xml: {err}") from None
    if version != "2.0":
        raise ValueError(f"{label}: {path.name} is an FMI {version} FMU; only FMI 2.0 is supported")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as err:
        raise ValueError(f"{label}: {shown} has no readable modelDescription.xml: "
                         f"{str(err).replace(str(path), shown)}") from None
    if md.coSimulation is None:
        raise ValueError(f"{label}: {path.name} is not a co-simulation FMU (Model Exchange only)")
    return md


def _unit(v) -> str | None:
    if v.unit:
        return v.unit
    return v.declaredType.unit if v.declaredType is not None and v.declaredType.unit else None


def interface_differences(original, replacement, used: set[str]) -> list[str]:
    """What `replacement` lacks or declares differently, for the variables in `used`."""
    theirs = {v.name: v for v in replacement.modelVariables}
    differences = []
    for v in original.modelVariables:
        if v.name not in used:
            continue
        w = theirs.get(v.name)
        if w is None:
            differences.append(f"{v.name}: missing ({v.causality} {v.type} [{_unit(v) or 'no unit'}])")
            continue
        if w.causality != v.causality:
            differences.append(f"{v.name}: causality {w.causality}, expected {v.causality}")
        if w.type != v.type:
            differences.append(f"{v.name}: type {w.type}, expected {v.type}")
        if _unit(v) and _unit(w) and _unit(v) != _unit(w):
            differences.append(f"{v.name}: unit {_unit(w)}, expected {_unit(v)}")
    return differences


def check_replacement(component: str, original, replacement_path: Path, used: set[str]):
    """The replacement's model description if it fits, else ValueError listing the differences."""
    replacement = load_model_description(replacement_path, f"--replace {component}")
    differences = interface_differences(original, replacement, used)
    if differences:
        raise ValueError(f"--replace {component}={replacement_path}: the interface differs from "
                         f"{original.modelName}'s:\n  - " + "\n  - ".join(differences))
    return replacement


# --- values against a variable ---------------------------------------------------------------

def declared_range(variable) -> tuple[float | None, float | None]:
    """(min, max) a variable declares, its own or its declared type's (None: no bound)."""
    declared = getattr(variable, "declaredType", None)
    bounds = []
    for attribute in ("min", "max"):
        text = getattr(variable, attribute, None)
        if text is None and declared is not None:
            text = getattr(declared, attribute, None)
        bounds.append(None if text is None else float(text))
    return bounds[0], bounds[1]


def _integer(value) -> int:
    if isinstance(value, numbers.Integral):
        return int(value)
    number = float(value)   # "3", "3.0", 3.0; ValueError/OverflowError otherwise
    if not number.is_integer():
        raise ValueError
    return int(number)


def typed_value(variable, value, label: str):
    """``value`` as the FMI type of ``variable`` (an fmpy ScalarVariable), checked against the
    type's range (a finite Real, an Integer in int32, an Enumeration item, true/false) and the
    variable's declared min/max; ValueError naming ``label``, the value and what is allowed."""
    kind = variable.type
    unit = f" [{_unit(variable)}]" if kind == "Real" and _unit(variable) else ""

    def refuse(allowed: str):
        return ValueError(f"{label} = {value!r} is not allowed: {allowed}")
    if kind == "Real":
        if isinstance(value, bool):
            raise refuse("must be a finite Real, not a Boolean")
        try:
            typed = float(value)
        except (TypeError, ValueError, OverflowError):
            raise refuse(f"must be a finite Real{unit}") from None
        if not math.isfinite(typed):
            raise refuse(f"must be a finite Real{unit}")
    elif kind in ("Integer", "Enumeration"):
        try:
            if isinstance(value, bool):
                raise ValueError
            typed = _integer(value)
        except (TypeError, ValueError, OverflowError):
            raise refuse(f"must be an {kind} (a whole number)") from None
        if not INT32_RANGE[0] <= typed <= INT32_RANGE[1]:
            raise refuse(f"an FMI {kind} is a 32-bit int, in [{INT32_RANGE[0]}, {INT32_RANGE[1]}]")
        items = getattr(getattr(variable, "declaredType", None), "items", None) or []
        if kind == "Enumeration" and items and typed not in {int(i.value) for i in items}:
            raise refuse("must be one of " + ", ".join(f"{i.value} ({i.name})" for i in items))
    elif kind == "Boolean":
        if isinstance(value, bool):
            typed = value
        elif isinstance(value, str) and value.strip().lower() in ("true", "false", "1", "0"):
            typed = value.strip().lower() in ("true", "1")
        elif isinstance(value, numbers.Integral) and int(value) in (0, 1):
            typed = bool(value)
        else:
            raise refuse("must be a Boolean: true or false")
    elif kind == "String":
        if not isinstance(value, str):
            raise refuse("must be a String")
        typed = value
    else:
        raise refuse(f"variables of type {kind} cannot be given a value")
    if kind in ("Real", "Integer"):
        lo, hi = declared_range(variable)
        if (lo is not None and typed < lo) or (hi is not None and typed > hi):
            shown = int if kind == "Integer" else float
            if lo is not None and hi is not None:
                allowed = f"must be in [{shown(lo)!r}, {shown(hi)!r}]"
            else:
                allowed = f"must be >= {shown(lo)!r}" if lo is not None else f"must be <= {shown(hi)!r}"
            raise refuse(f"{allowed}{unit} (the range {variable.name} declares)")
    return typed

