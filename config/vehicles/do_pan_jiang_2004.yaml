# Nominal coefficients of the 5-DOF model (4).
name: do_pan_jiang_2004
provenance: >-
  The paper's Table 1 cites [54], whose values are not in our copy. This is the set that is standard for
  exactly this model in the literature: K. D. Do, J. Pan, Z. P. Jiang, "Robust and adaptive path following
  for underactuated autonomous underwater vehicles", Ocean Engineering 31 (2004); m = 185 kg AUV, widely
  reused. BGzW = zG W - zB B = 185 kg * 9.81 m/s^2 * 0.02 m = 36.3 N m.
coefficients:
  m11: 215.0   # kg
  m22: 265.0   # kg
  m33: 265.0   # kg
  m55: 80.0    # kg m^2
  m66: 80.0    # kg m^2
  Xu: 70.0     # kg/s
  Yv: 100.0    # kg/s
  Zw: 100.0    # kg/s
  Mq: 50.0     # kg m^2/s
  Nr: 50.0     # kg m^2/s
  Xuu: 100.0   # kg/m
  Yvv: 200.0   # kg/m
  Zww: 200.0   # kg/m
  Mqq: 100.0   # kg m^2
  Nrr: 100.0   # kg m^2
  BGzW: 36.3   # N m
