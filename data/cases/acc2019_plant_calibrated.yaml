# The acc2019 case with the controller's surrogate calibrated to the built-in emulator plant
# (issue 15): the cycle of the paper closed on the plant instead of on SOWFA.
# - model: floris-gch (the plant's formulation, FLORIS 4.7's Gauss-Curl hybrid), its six wake
#   parameters fitted by
#     robustwf calibrate --from-plant emulator --model floris-gch \
#         --bounds BOUNDS --out data/cases/acc2019_emulator_gch_params.yaml
#   (BOUNDS: the paper's, with ad in [-126, 126] m and bd in [-0.04, 0.04] so that the FLORIS
#   value 0 lies inside) to the paper's single-turbine calibration set generated from the
#   plant's own steady flow (22 cases, slices at 3, 5, 7, 10 D; RMSE 0.0037 m/s). The plant's
#   physics is GCH too, so the fit recovers its parameters (the file's header shows them).
# - inflow shear: the site's power law, 1 / ln(z_hub / z0) with the LES's z0 = 2e-4 m (what
#   the plant uses); the surrogate averages the rotor over FLORIS's disc cubature.
# - the batch estimator gives each turbine its own advected inflow, models the wake delay of
#   set-point changes and fits a farm-wide direction offset with the readings as prior
#   (robustwf.estimation.advection), over the whole control period (600 s; the paper's 300 s
#   window left half the information unused: python studies/ti_estimator_ablation.py); the
#   readings' error time scale is the plant's default (60 s).
base: acc2019
name: acc2019_plant_calibrated
model:
  name: floris-gch
  params: {file: acc2019_emulator_gch_params.yaml}
inflow:
  shear_exponent: 0.07704
estimator:
  batch:
    inflow: advected
    window_s: 600.0
    fit_direction: true
    direction_error_tau_s: 60.0
    rotor_grid: cubature3
