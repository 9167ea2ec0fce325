"""Every output of the project in one place, one concern per module.

- :mod:`~agents.reports.plotting`: the Agg backend and the one way figures are saved;
- :mod:`~agents.reports.html`: the one HTML writer (pages, tables, figures, escaping);
- :mod:`~agents.reports.maps`: the component maps, their tables and figures;
- :mod:`~agents.reports.missions`: the mission figure (Fig. 13);
- :mod:`~agents.reports.dp`: the results, figures and Table 3 of DP solves;
- :mod:`~agents.reports.evaluation`: the evaluation's figures and ``report.html``;
- :mod:`~agents.reports.findings`: the paper's findings set against ours;
- :mod:`~agents.reports.paper`: the ``index.html`` of ``exms reproduce``.
"""
