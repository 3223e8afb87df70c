"""Analysis and report scripts: they import flatctl and write only under reports/."""
