"""The pure engine of the pedestal console: the paper's models and algorithms, no I/O, no clock.

Nothing here imports :mod:`backend`; lengths are mm, angles radians inside the maths and
degrees at the edges (``_deg``). Import the module you need (the kernels compile with numba on
first use, so this package imports none of them itself):

* Mechanism (section 3): :mod:`.geometry` (``Geometry``, ``Envelope``, ``TABLE_IV``),
  :mod:`.geometry_loader` (geometry files, checked), :mod:`.kinematics` (``inverse``,
  ``forward``, ``dtheta_dpitch``, ``jacobian``, ``check_geometry``; derivation in
  ``docs/kinematics.md``), :mod:`.kinematics_table` (Eqs. 10 and 12 as a lookup table: the
  simulator's and the control loop's forward kinematics).
* Control (section 4): :mod:`.fuzzy` (the fuzzy system of Table II and its compiled kernels),
  :mod:`.control` (PI / FPI outer loop, ``DualLoopController``), :mod:`.drive` (the board's
  inner speed loops), :mod:`.plant` (the simulated drive train; constants in
  ``docs/plant.md``).
* Motion: :mod:`.trajectory` (Eqs. 22 and 25, waypoints, the feasibility check),
  :mod:`.setpoint` (goto, jog and stop profiles), :mod:`.modes` (the mode state machine).
* Evaluation (section 5): :mod:`.simulate` (the closed loop of Figs. 6 and 10), :mod:`.itae`
  (Eq. 23), :mod:`.compare` (controllers over plant seeds), :mod:`.tuning` (differential
  evolution, Eq. 24), :mod:`.calibration` (the plant against the prototype's figures).
* Satellites: :mod:`.orbits` (TLE, look angles, passes), :mod:`.element_age`,
  :mod:`.trackplan` (a pass the sliders can follow), :mod:`.tracksim` (a pass tracked offline),
  :mod:`.pass_prediction` (the passes of a window, their envelope cost and JSON, as served).
"""
