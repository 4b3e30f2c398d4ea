"""The computations of the book's chapters, one module per chapter, apart from their drawing.

A chapter's experiment module measures or loads its data, runs its designs and its checks on the
true units, and returns each result as a frozen dataclass whose fields say what they hold (units,
and whether a verdict is exact or holds on the measured lines only). Results are cached per
process and per argument set (``functools.lru_cache``; a call that raises is not cached), so a
chapter, its figures and the tests share one computation. The drawing is in
``hddlib.figures``, whose functions take these results and import no solver.

* :mod:`hddlib.experiments.bagherieh`: Bagherieh & Horowitz (2018), data-driven mixed H2/H-infinity
  design of a dual-stage drive (the rig data, the Table I designs under conditions I and II, the
  true-model checks and margins, the Fig. 12 reduction, the Fig. 13 experiment and the stopping
  rule's knife edges);
* :mod:`hddlib.experiments.capstone`: the capstone, from a production lot's FRFs to a shipped
  controller (design lot, Kinney weights, the two designs, the add-on and Theorem 3, the chapter's
  lots and their statistics, Section 7's tightened design and its check);
* :mod:`hddlib.experiments.chen`: Chen & Tomizuka (2016), reduced-complexity Youla
  parameterisation for DISO loops (the benchmark and its factorisation, the band, peak-filter and
  repetitive add-ons, the audio and RRO simulations, Theorem 3 on the lines and over the whole
  circle);
* :mod:`hddlib.experiments.hardware`: the chapter "The simulated drive" (actuators, populations,
  disturbances, rig measurements, the baseline loop and its PES);
* :mod:`hddlib.experiments.kinney`: Kinney, de Callafon & de Oliveira (2007), spectral
  over-bounding of FRF data (the data set-up, the LP and SDP over-bounds, the grid refinement,
  the Fig. 4 controller, the control-relevant bound and the whole-circle checks).

The chapter modules are not imported here (each pulls in its solvers): import the one you need,
``from hddlib.experiments import kinney``.
"""

__all__: list[str] = []
