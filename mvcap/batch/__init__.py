"""Studies: many trials, each an ordinary run directory made by :func:`mvcap.run.pipeline.run_pipeline`.

- :mod:`mvcap.batch.study` finds the trials of a study (Pose2Sim's session layout or a CSV manifest);
- :mod:`mvcap.batch.trial` runs one trial on a worker (skip when finished, resume, atomic move into place);
- :mod:`mvcap.batch.executors` sends the trials to a local process pool, a Dask scheduler or a
  SLURM/PBS/LSF cluster through dask-jobqueue (Dask is imported only there, ``pip install 'mvcap[cluster]'``);
- :mod:`mvcap.batch.summary` writes ``study.csv``, ``study.json`` and ``index.html``;
- :mod:`mvcap.batch.driver` joins them for ``mvcap batch`` (:mod:`mvcap.cli.batch` only parses and reports).

This package sits above the pipeline: it imports the pipeline's entry point and the run directory, nothing else of the stages.
"""
