"""The book's figures, one module per book part, each with ``reproduce(out_dir) ->
hddlib.reproduce.PartResult``.

:mod:`hddlib.figures.kinney` and :mod:`hddlib.figures.capstone` only draw: their functions take
the frozen results of :mod:`hddlib.experiments.kinney` and :mod:`hddlib.experiments.capstone`,
importing no solver; :mod:`hddlib.figures.production` draws a production lot's histograms
(:meth:`hddlib.production.YieldResult.histogram`) for ``python -m hddlib yield``. The other
modules keep one function per paper figure that computes what it draws and returns the figure
and the data it plots."""
