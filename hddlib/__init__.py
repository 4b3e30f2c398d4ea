"""hddlib: the algorithms of three HDD servo-control papers and a simulated dual-stage drive.

* :mod:`hddlib.hardware` — the simulated drive (models, variability, disturbances, FRF rig, servo
  simulator).
* :mod:`hddlib.overbound` — spectral over-bounding of FRF data (Kinney, de Callafon, de Oliveira).
* :mod:`hddlib.datadriven` — mixed H2/H-infinity data-driven design (Bagherieh & Horowitz).
* :mod:`hddlib.youla` — reduced-complexity Youla parameterisation (Chen & Tomizuka).
* :mod:`hddlib.frequency`, :mod:`hddlib.plotting`, :mod:`hddlib.reproduce` — shared pieces.
"""

__version__ = "0.1.0"
