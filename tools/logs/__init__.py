"""Reading sessions back: the .rrd reader and probe, the walk's per-tick arrays, selection, the teacher's delay, repair."""
