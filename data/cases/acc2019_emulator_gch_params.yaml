model: floris-gch
params:
  alpha: 0.575986114678556
  beta: 0.07692450798698086
  ka: 0.281093278039301
  kb: 0.0036016973709236295
  ad: 0.00120687320606962
  bd: -2.9487902016589116e-06
  ti_constant: 0.5
  ti_ai: 0.8
  ti_initial: 0.1
  ti_downstream: -0.32
  tip_speed_ratio: 8.0
calibration:
  fitted:
    alpha:
      value: 0.575986114678556
      stderr: 0.00018255203981496022
      bounds:
      - 0.145
      - 2.32
    beta:
      value: 0.07692450798698086
      stderr: 5.985250045206648e-05
      bounds:
      - 0.01925
      - 0.308
    ka:
      value: 0.281093278039301
      stderr: 0.000153700451349255
      bounds:
      - 0.0959
      - 1.53
    kb:
      value: 0.0036016973709236295
      stderr: 1.322311481070364e-05
      bounds:
      - 0.000925
      - 0.0148
    ad:
      value: 0.00120687320606962
      stderr: 0.0033811591839241753
      bounds:
      - -126.0
      - 126.0
    bd:
      value: -2.9487902016589116e-06
      stderr: 5.335647775867143e-06
      bounds:
      - -0.04
      - 0.04
  rmse_m_s: 0.0036591891194714364
  rmse_initial_m_s: 0.05008025983041998
  rmse_by_distance_m_s:
    3D: 0.001881938618683031
    5D: 0.0042678852244250965
    7D: 0.004076158071810111
    10D: 0.003897057629608935
  rmse_by_distance_initial_m_s:
    3D: 0.002908050865920283
    5D: 0.04061821252144345
    7D: 0.05987184634719176
    10D: 0.06920401552967749
  rmse_by_case_m_s:
    ti060_yaw-30_pitch0: 0.007658967546147003
    ti060_yaw-20_pitch0: 0.005014028222685317
    ti060_yaw-10_pitch0: 0.0013138839611761808
    ti060_yaw+00_pitch0: 0.003695601890762011
    ti060_yaw+10_pitch0: 0.0009071491336549968
    ti060_yaw+20_pitch0: 0.005927215373496654
    ti060_yaw+30_pitch0: 0.008174511067146754
    ti060_yaw+00_pitch1: 0.003082282736097299
    ti060_yaw+00_pitch2: 0.0027713307097457277
    ti060_yaw+00_pitch3: 0.0024767953685309427
    ti060_yaw+00_pitch4: 0.002206836233650807
    ti100_yaw-30_pitch0: 0.0024097817789308063
    ti100_yaw-20_pitch0: 0.0009508840849776989
    ti100_yaw-10_pitch0: 0.0020311583888391986
    ti100_yaw+00_pitch0: 0.0031377674514339753
    ti100_yaw+10_pitch0: 0.001533150867172126
    ti100_yaw+20_pitch0: 0.001443502696900855
    ti100_yaw+30_pitch0: 0.0034296615888027206
    ti100_yaw+00_pitch1: 0.0029416884880960753
    ti100_yaw+00_pitch2: 0.002726102077335703
    ti100_yaw+00_pitch3: 0.002502810680394517
    ti100_yaw+00_pitch4: 0.0022797620384085227
  success: true
  message: 'Maximum number of iterations has been exceeded.; polish: `ftol` termination
    condition is satisfied.'
  n_parameter_sets: 10921
  n_batched_calls: 176
  generations: 150
  wall_time_s: 121.8925894870008
  cpu_time_s: 61.800156816
  n_points: 57728
  at_bounds: []
  reference: background
  blockage: true
  stderr_note: from the Jacobian assuming independent residuals (optimistic for correlated
    slice points)
  n_cases: 22
  data: generated
  data_source: 'robustwf emulator plant''s steady flow: floris-gch (EmulatorPhysics(convection_factor=0.7,
    model=''floris-gch'', params=''sowfa_acc2019'', rotor_grid=''cubature3'', cosine_loss_exponent=1.99)),
    shear 0.0768226'
  plant: emulator
  case: acc2019
