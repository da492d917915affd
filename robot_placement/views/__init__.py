"""What users see: text and JSON reports (:mod:`.report`), the HTML report (:mod:`.html_report`),
plots (:mod:`.plots`, matplotlib) and the meshcat view (:mod:`.viz`).

Nothing here is imported by the evaluation or the optimizers; matplotlib and meshcat are
imported only when a plot or a view is made.
"""
