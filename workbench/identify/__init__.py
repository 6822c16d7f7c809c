"""Identification of the rigid axis and its friction law from measured data.

``identify(record) -> IdentificationResult``: IDIM-LS with HAC intervals and identifiability
checks (:mod:`workbench.identify.core`); records from CSV or MATLAB files
(:mod:`workbench.identify.data`); filtered differentiation (:mod:`workbench.identify.signals`);
the fits (:mod:`workbench.identify.fit`) and their covariance (:mod:`workbench.identify.hac`).

Examples
--------
>>> from workbench.identify import identify, load_record   # doctest: +SKIP
>>> res = identify(load_record("DATA_EMPS_training.mat", "t=t,position=qm,input=vir", "gtau"))  # doctest: +SKIP
"""
from workbench.identify.core import IdentificationResult, Parameter, identify
from workbench.identify.data import Record, load_record, parse_columns

__all__ = ["identify", "IdentificationResult", "Parameter", "Record", "load_record", "parse_columns"]
