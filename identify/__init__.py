"""bilatune.identify: the rig identified from its own records, with intervals.

- ``master(t, force, position=... | velocity=...)``: the haptic master V(s) = 1/(Mv·s + Bv);
- ``stage(t, reference, position)``: the nanotranslator 1/((τ1·s + 1)(τ2·s + 1)), with its
  gain and dead time checked;
- ``cantilever(t, deflection | f, psd, ...)``: kc from the thermal noise (and Sader's
  method), with f0 and Q.

Each answer has ``estimates`` {name: {value, low, high}} (95 %, SI), ``fit`` {nrmse,
whiteness_p, samples}, ``warnings`` [{code, message}], and ``plant`` + ``uncertainty``
(master, stage) or ``kc`` (cantilever) as a tuning takes them. ``read_csv`` reads a record.
Imports models/ only (numpy, scipy).
"""

from .cantilever import DETECTION_FACTORS, cantilever, sader_stiffness
from .master import master
from .records import MAX_ROWS, CsvReader, read_csv
from .result import (
    CantileverResult,
    Estimate,
    IdentifiedPlant,
    IdentifiedUncertainty,
    MasterResult,
    StageResult,
)
from .run import KINDS, combine, identify, plot_data
from .stage import stage

__all__ = [
    "DETECTION_FACTORS",
    "KINDS",
    "MAX_ROWS",
    "CantileverResult",
    "CsvReader",
    "Estimate",
    "IdentifiedPlant",
    "IdentifiedUncertainty",
    "MasterResult",
    "StageResult",
    "cantilever",
    "combine",
    "identify",
    "master",
    "plot_data",
    "read_csv",
    "sader_stiffness",
    "stage",
]
