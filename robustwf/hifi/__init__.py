"""High-fidelity data: dataset schemas, readers and the OpenFOAM RANS actuator-disk generator.

- :mod:`robustwf.hifi.schema` -- the xarray schemas (flow slices, turbine time series, farm
  flow fields), validation and atomic NetCDF I/O;
- :mod:`robustwf.hifi.readers` -- SOWFA ``turbineOutput`` files and OpenFOAM ``surfaces``
  (raw and VTK), ``probes`` and ``volFieldValue`` outputs;
- :mod:`robustwf.hifi.foam` -- writing and running one OpenFOAM v1912 case;
- :mod:`robustwf.hifi.openfoam` -- the case sets and ``python -m robustwf.hifi.openfoam
  generate``;

The shipped data (``data/hifi/``) are steady k-omega SST RANS actuator-disk solutions, not LES.
"""
