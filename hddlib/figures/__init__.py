"""One module per book part; each has ``reproduce(out_dir) -> hddlib.reproduce.PartResult`` and one
function per paper figure that returns the figure and the data it plots."""
