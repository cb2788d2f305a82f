"""The MEMS vibratory gyroscope from first principles (thesis Chapter 3).

Modules, one concept each:

- :mod:`.design`: the device description (:class:`~.design.GyroDesign`), beam formulas
  (3.20)-(3.32), the default 2-DoF-drive design and the 2-DoF-sense topology, design rules;
- :mod:`.lumped`: the lumped 3-DoF model, M, C, K and the Coriolis matrix, E(T), the
  T-matrix frequency response (3.14)-(3.19), modes and the flat region;
- :mod:`.readout`: pick-off, demodulation, low-pass filter and output stage;
- :mod:`.faults`: bias, quadrature, turn-on draws, non-linearity and noise (3.36)-(3.38);
- :mod:`.device`: a device (design + read-out + faults) at an operating temperature: drive
  phasor, the sense mode's complex-envelope modes, calibration and scale factor;
- :mod:`.fullsim`: exact matrix-exponential time simulation of the mechanics with drive,
  rate input, pick-off, synchronous demodulation and low-pass;
- :mod:`.reduced`: the complex-envelope in-loop model, stepped in pure Python;
- :mod:`.presets`: "thesis", "datasheet", "ideal" as physical parameter sets;
- :mod:`.allan`: overlapping Allan deviation and its read-offs;
- :mod:`.characterise`: the Chapter 3 study, CSV and PNG outputs, summary.

SI inside (m, kg, s, N, K, rad, rad/s); degrees only in CSV/plots for people.
"""
