"""Campaigns (docs/campaigns.md): sweeps as data (:mod:`.spec`), cells and provenance (:mod:`.cells`),
engines (:mod:`.engine`: pool, Dask), the Parquet store (:mod:`.store`), figures (:mod:`.analysis`) and
the generated report (:mod:`.report`). Runs go through :func:`obm_control.runner.simulate`."""
