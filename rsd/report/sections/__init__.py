"""The report's sections, one module per section; :mod:`rsd.report.build` assembles them."""
