"""Simulator of the flexible concrete-pump boom (paper section 2-5): beam shapes and mechanics,
actuators and hydraulics, disturbance, control and its tuning, sensors, scenarios, the
simulation driver (``simulate``), the ``--modes`` and channel helpers, and the runs behind the
paper's figures (``paper``). It imports no estimator: an estimator in the loop is passed in."""
