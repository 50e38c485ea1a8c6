# DTU 10-MW reference wind turbine: windIO turbine file (power in W).
# Source: DTU Wind Energy PyWake py_wake/examples/data/dtu10mw.py (MIT, TOPFARM; see
# data/LICENSES.md), power converted from kW to W; PyWake cites C. Bak et al.,
# 'Description of the DTU 10 MW Reference Wind Turbine', DTU Wind Energy Report-I-0092,
# July 2013, Table 3.5 (power [kW] and Ct at 4-25 m/s; D = 178.3 m, hub 119 m).
name: DTU10MW
hub_height: 119.0
rotor_diameter: 178.3
performance:
  power_curve:
    power_wind_speeds: [4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0, 17.0, 18.0, 19.0, 20.0, 21.0, 22.0, 23.0, 24.0, 25.0]
    power_values: [280200.0, 799100.0, 1532700.0, 2506100.0, 3730700.0, 5311800.0, 7286500.0, 9698300.0, 10639100.0, 10648500.0, 10639300.0, 10683700.0, 10642000.0, 10640000.0, 10639900.0, 10652800.0, 10646200.0, 10644000.0, 10641200.0, 10639500.0, 10643600.0, 10635700.0]
  Ct_curve:
    Ct_wind_speeds: [4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0, 17.0, 18.0, 19.0, 20.0, 21.0, 22.0, 23.0, 24.0, 25.0]
    Ct_values: [0.923, 0.919, 0.904, 0.858, 0.814, 0.814, 0.814, 0.814, 0.577, 0.419, 0.323, 0.259, 0.211, 0.175, 0.148, 0.126, 0.109, 0.095, 0.084, 0.074, 0.066, 0.059]
