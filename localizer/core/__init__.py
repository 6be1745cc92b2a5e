"""The fusion core of the paper's method (seed section 2), pure numpy/scipy.

* :mod:`~localizer.core.motion` — velocity fusion of gyro, accelerometer, wheel speed and
  steering into u (seed section 2.2) and the odometry-scale estimator;
* :mod:`~localizer.core.hd_cells` — head-direction cells (seed Eq. 1, Appendix A);
* :mod:`~localizer.core.pose_cells` — the continuous attractor network of pose cells
  (seed Eqs. 3-7, 11, 12);
* :mod:`~localizer.core.fix_fusion` — the dead-reckoning covariance between pose fixes
  and the gated Kalman update of each fix;
* :mod:`~localizer.core.kalman` — that gated update (chi-square gate, gain, Joseph or
  standard form), shared with the EKF baselines;
* :mod:`~localizer.core.history` — the short odometry history for latency compensation;
* :mod:`~localizer.core.can_localizer` — the streaming localizer that drives them;
* :mod:`~localizer.core.params` — their frozen parameter sets, defaults from the paper;
* :mod:`~localizer.core.inputs` — the input screening every method shares.

No module here does file I/O, plotting, logging or CLI work (``tests/test_architecture.py``).
"""
