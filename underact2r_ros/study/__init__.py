"""Studies: the study file, its runs, the results database, the report."""
