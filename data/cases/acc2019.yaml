# The 9-turbine benchmark case of Doekemeijer, Fleming & van Wingerden (ACC 2019).
# Sources: the paper (doekemeijer2019_tutorial.tex) and the public case files and controller code
# (TUDelft-DataDrivenControl/SOWFA archivedCases/ACC2019, Bartdoekemeijer/zeromqServerFLORIS
# florisSSC.m); see ../shared/reference/acc2019_case.md. Where paper and code disagree the paper's
# value is the default and the code's is noted.
name: acc2019
farm:
  x: [868.0, 868.0, 868.0, 1500.0, 1500.0, 1500.0, 2132.0, 2132.0, 2132.0]
  y: [1120.8, 1500.0, 1879.2, 1120.8, 1500.0, 1879.2, 1120.8, 1500.0, 1879.2]
turbine:
  type: nrel5mw
  rotor_diameter: 126.4      # surrogate (FLORISSE_M); the LES used 126 m
  hub_height: 90.0
model:
  name: bastankhah2016
  # The paper's calibrated set; the published controller actually ran on FLORISSE_M's defaults
  # because it assigned the calibrated set to an unused variable. Chosen on purpose: "paper".
  params: paper
inflow:
  wind_speed: 8.0            # true ambient wind speed at hub height [m/s]
  wind_direction: 270.0      # meteorological [deg]; the paper's 0 deg relative = 270
  turbulence_intensity: 0.06
  air_density: 1.225         # LES; FLORISSE_M used 1.1716
  shear_exponent: 0.0        # uniform inflow in the surrogate
controller:
  control_period: 600.0      # [s]
  first_update: 600.0        # [s]
  estimation_window: 300.0   # [s] paper; the code averaged 300 samples = 150 s
  estimator_weights: [3, 3, 3, 2, 2, 2, 1, 1, 1]
  wind_speed_bounds: [6.0, 10.0]
  ti_bounds: [0.0, 0.40]
  wind_direction_sigma_turbine: 6.0   # [deg] per-turbine estimate (Bertele et al. 2017)
  yaw_bounds: [-25.0, 25.0]  # paper; pinned code +-45 (later +-30)
  pitch_bounds: [0.0, 5.0]
  robust_points: 5
  # the paper's frame: phi counter-clockwise from 270 deg, so +10 deg is wind from 260 deg
  open_loop_xi: {wind_direction_offset: 10.0, turbulence_intensity: 0.01, wind_speed: 6.5}
simulation:
  duration: 2000.0           # [s]
  dt: 0.5                    # [s]
