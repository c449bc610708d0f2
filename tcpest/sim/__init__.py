"""Simulator of the flexible concrete-pump boom (paper section 2-5): beam shapes and mechanics,
actuators and hydraulics, disturbance, control and its tuning, sensors (planar or 3-axis on a
slewing turret), scenarios and slew profiles, the simulation driver (``simulate``), the same log
with and without slews (``slewing``), the ``--modes`` and channel helpers, and the runs behind
the paper's figures (``paper``). It imports no estimator: an estimator in the loop is passed in."""
