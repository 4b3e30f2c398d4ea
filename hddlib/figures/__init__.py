"""The book's figures: drawing only, one module per book part, each with ``reproduce(out_dir) ->
hddlib.reproduce.PartResult``.

Every module here draws results that :mod:`hddlib.experiments` computes and imports no solver,
model or design module (``tests/test_layering.py`` checks it): :mod:`hddlib.figures.hardware`,
:mod:`hddlib.figures.kinney`, :mod:`hddlib.figures.bagherieh`, :mod:`hddlib.figures.chen` and
:mod:`hddlib.figures.capstone` take the frozen results of the experiments module of the same
name (each function takes a result, accepts ``ax``/``axes`` and returns the figure);
:mod:`hddlib.figures.production` draws a production lot's histograms
(:meth:`hddlib.production.YieldResult.histogram`) for ``python -m hddlib yield``;
:mod:`hddlib.figures.diagrams` draws the papers' block diagrams in code. A part's ``reproduce``
calls its experiments, then draws and saves.
"""
