"""The book's figures, one module per book part, each with ``reproduce(out_dir) ->
hddlib.reproduce.PartResult``.

:mod:`hddlib.figures.kinney` only draws: ``plot_*(result, ax=None)`` from the frozen results of
:mod:`hddlib.experiments.kinney`, importing no solver. The other modules keep one function per
paper figure that computes what it draws and returns the figure and the data it plots, except
:func:`hddlib.figures.capstone.plot_tight_sweep`, which draws from
:func:`hddlib.capstone.tight_sweep`'s result."""
