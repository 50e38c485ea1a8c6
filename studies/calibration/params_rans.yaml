model: bastankhah2016
params:
  alpha: 5.033259386746576
  beta: 0.038500000000280726
  ka: 0.24936617822479762
  kb: 0.0009250000000163445
  ad: 0.01229165016292907
  bd: -0.0025000000000370325
  ti_constant: 0.73
  ti_ai: 0.8325
  ti_initial: 0.0325
  ti_downstream: -0.32
calibration:
  fitted:
    alpha:
      value: 5.033259386746576
      stderr: 0.07687072999481594
      bounds:
      - 0.58
      - 9.28
    beta:
      value: 0.038500000000280726
      stderr: 0.010535360494183011
      bounds:
      - 0.0385
      - 0.616
    ka:
      value: 0.24936617822479762
      stderr: 0.003761587188137867
      bounds:
      - 0.0959
      - 1.53
    kb:
      value: 0.0009250000000163445
      stderr: 0.0002870144172319152
      bounds:
      - 0.000925
      - 0.0148
    ad:
      value: 0.01229165016292907
      stderr: 0.0010697817358656639
      bounds:
      - -1.0
      - 1.0
    bd:
      value: -0.0025000000000370325
      stderr: 0.0002008532552336593
      bounds:
      - -0.04
      - -0.0025
  rmse_m_s: 0.12849095721149162
  rmse_initial_m_s: 0.1935171994678044
  rmse_by_distance_m_s:
    3D: 0.12261193598761747
    5D: 0.12471415001225458
    7D: 0.13214563163542162
    10D: 0.1341265459193899
  rmse_by_distance_initial_m_s:
    3D: 0.23331327522035533
    5D: 0.1855463573280468
    7D: 0.17277328906411252
    10D: 0.17630224455082846
  rmse_by_case_m_s:
    ti060_yaw-30_pitch0: 0.11622532373405939
    ti060_yaw-20_pitch0: 0.12391271102931817
    ti060_yaw-10_pitch0: 0.127399960078422
    ti060_yaw+00_pitch0: 0.12983658481681443
    ti060_yaw+10_pitch0: 0.1311641056232377
    ti060_yaw+20_pitch0: 0.1291689242692818
    ti060_yaw+30_pitch0: 0.12097561677755707
    ti060_yaw+00_pitch1: 0.11870703444853319
    ti060_yaw+00_pitch2: 0.1072928098680921
    ti060_yaw+00_pitch3: 0.09569641870281205
    ti060_yaw+00_pitch4: 0.08425720245515868
    ti100_yaw-30_pitch0: 0.1370920113274056
    ti100_yaw-20_pitch0: 0.1507649812511104
    ti100_yaw-10_pitch0: 0.1513040167579668
    ti100_yaw+00_pitch0: 0.1503551742035433
    ti100_yaw+10_pitch0: 0.15257662957725016
    ti100_yaw+20_pitch0: 0.1524034435223232
    ti100_yaw+30_pitch0: 0.13852882843988756
    ti100_yaw+00_pitch1: 0.13825790170268037
    ti100_yaw+00_pitch2: 0.1258790965514304
    ti100_yaw+00_pitch3: 0.11356171798817691
    ti100_yaw+00_pitch4: 0.10151779766836821
  success: true
  message: 'Optimization terminated successfully.; polish: `ftol` termination condition
    is satisfied.'
  n_parameter_sets: 9126
  n_batched_calls: 150
  generations: 125
  wall_time_s: 31.65944680099983
  cpu_time_s: 31.648360114000003
  n_points: 57728
  at_bounds:
  - beta
  - kb
  - bd
  reference: background
  blockage: true
  stderr_note: from the Jacobian assuming independent residuals (optimistic for correlated
    slice points)
  n_cases: 22
  data: data/hifi/calibration_rans.nc
