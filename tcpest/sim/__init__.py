"""Simulator of the flexible concrete-pump boom (paper section 2-5): mechanics, disturbance,
control, sensors, scenarios and the simulation driver."""
