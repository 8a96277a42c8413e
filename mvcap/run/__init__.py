"""``mvcap run``: its settings (:mod:`~mvcap.run.config`), inputs (:mod:`~mvcap.run.inputs`), cache keys
(:mod:`~mvcap.run.keys`), the run's side of the detect stage (:mod:`~mvcap.run.detect`), several people and
``--person all`` (:mod:`~mvcap.run.people`), and the driver that joins the stages (:mod:`~mvcap.run.pipeline`)."""
