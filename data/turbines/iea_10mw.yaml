# IEA Wind 10-MW offshore reference turbine (IEA-10.0-198-RWT): windIO turbine file (power in W).
# Source: NREL FLORIS v4.7 floris/turbine_library/iea_10MW.yaml (BSD-3-Clause,
# Alliance for Energy Innovation LLC; see data/LICENSES.md), power converted from kW to W.
# FLORIS's notes on the data:
#   https://github.com/NREL/turbine-models/blob/master/Offshore/IEA_10MW_198_RWT.csv
#   Note: Generator efficiency of 94% used. Small power variations above rated removed.
name: iea_10MW
hub_height: 119.0
rotor_diameter: 198.0
performance:
  power_curve:
    power_wind_speeds: [0.0, 2.9, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 9.5, 10.0, 10.5, 11.0, 11.5, 12.0, 13.0, 14.0, 15.0, 16.0, 18.0, 20.0, 25.0, 25.01, 50.0]
    power_values: [0.0, 0.0, 35601.56, 414060.60000000003, 1009906.8600000001, 1855023.26, 2963014.42, 4440264.84, 6330828.56, 7392132.74, 8514328.24, 9691105.78, 10000000.0, 10000000.0, 10000000.0, 10000000.0, 10000000.0, 10000000.0, 10000000.0, 10000000.0, 10000000.0, 10000000.0, 0.0, 0.0]
  Ct_curve:
    Ct_wind_speeds: [0.0, 2.9, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 9.5, 10.0, 10.5, 11.0, 11.5, 12.0, 13.0, 14.0, 15.0, 16.0, 18.0, 20.0, 25.0, 25.01, 50.0]
    Ct_values: [0.0, 0.0, 0.915, 0.926, 0.921, 0.895, 0.885, 0.873, 0.827, 0.789, 0.754, 0.721, 0.591, 0.49, 0.418, 0.318, 0.251, 0.203, 0.167, 0.119, 0.088, 0.049, 0.0, 0.0]
